"""excav_gym.parallel: one map on the process pool or Ray, the planner sweeps'
``--backend``/``--ray-address`` (bad input: one line), identical results on both
backends, and a one-node Ray cluster started here and used by address."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from excav_gym import parallel

ROOT = Path(__file__).resolve().parents[1]
TINY_COMPARE = ["compare", "--table", "1", "--starts", "1", "--three-phase-grid", "small",
                "--conditions", "x0.8_z0_k1 x0.6_z0_k1", "--figure", "x0.8_z0_k1",
                "--no-progress"]
TIMINGS = ("wall_time_s", "solve_time_s", "figure")
_HAS_RAY = importlib.util.find_spec("ray") is not None
"""The base install has no Ray: the address check then never runs (the backend check first)."""

def _square(x: int) -> int:
    return x * x + _OFFSET


_OFFSET = 0


def _init(offset: int) -> None:
    global _OFFSET
    _OFFSET = offset


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _strip(d):
    """``d`` without its timings (the only thing a backend may change)."""
    if isinstance(d, dict):
        return {k: _strip(v) for k, v in d.items() if k not in TIMINGS}
    if isinstance(d, list):
        return [_strip(v) for v in d]
    return d


def _compare(out: Path, *extra: str) -> dict:
    from planners.cli import main

    assert main([*TINY_COMPARE, "--out", str(out), "--workers", "2", *extra]) == 0
    return _strip(json.loads((out / "table1.json").read_text()))


# --------------------------------------------------------------------- the pool
def test_process_pool_and_in_process_give_the_same_indexed_results():
    items = [3, 1, 4, 1, 5]
    with parallel.open_pool("process", 2, _square, _init, (10,)) as pool:
        got = dict(pool.imap(items))
    assert got == {i: x * x + 10 for i, x in enumerate(items)}
    with parallel.open_pool("process", 1, _square, _init, (10,)) as pool:  # in this process
        assert list(pool.imap(items)) == sorted(got.items())
        assert sorted(pool.map(items)) == sorted(got.values())
    _init(0)
    assert set(parallel.BACKENDS) == {"process", "ray"}
    from agents import distributed  # the agents' old names still work

    assert distributed.RayPool is parallel.RayPool and distributed.BACKENDS is parallel.BACKENDS


def test_bad_backend_input_is_one_line(monkeypatch):
    with pytest.raises(ValueError, match=r"--backend 'dask' is invalid; allowed: process, ray"):
        parallel.open_pool("dask", 2, _square)
    with pytest.raises(ValueError, match="--ray-address needs --backend ray"):
        parallel.check_backend("process", "127.0.0.1:6379")
    for bad in ("nohostport", "h:0", "h:99999", "a b:1"):
        with pytest.raises(ValueError, match=r"--ray-address '.*' is invalid: HOST:PORT"):
            parallel.check_address(bad)
    with pytest.raises(ValueError, match=r"--ray-address 127\.0\.0\.1:\d+: no Ray cluster answers"):
        parallel.check_address(f"127.0.0.1:{_free_port()}")  # nothing listens there
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ValueError, match=r"--backend ray needs the package ray"):
        parallel.open_pool("ray", 2, _square)


@pytest.mark.parametrize("command", [["compare", "--table", "1"], ["reproduce", "--quick"]])
def test_planner_sweeps_report_bad_backends_in_one_line(command, capsys, monkeypatch):
    from planners.cli import main

    cases = [(["--backend", "dask"], "error: --backend 'dask' is invalid; allowed: process, ray"),
             (["--ray-address", "h:1"], "error: --ray-address needs --backend ray"),
             (["--backend", "ray", "--ray-address", f"127.0.0.1:{_free_port()}"],
              "no Ray cluster answers there" if _HAS_RAY else "--backend ray needs the package")]
    for extra, msg in cases:
        assert main([*command, "--out", "/nonexistent/never", *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert msg in err and "\n" not in err, err
    monkeypatch.setitem(sys.modules, "ray", None)
    assert main([*command, "--backend", "ray"]) == 2
    assert "--backend ray needs the package ray" in capsys.readouterr().err


def test_planner_bench_has_the_backend_flags(capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("planner_bench_p", ROOT / "benchmarks" / "planner_bench.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    a = bench.build_parser().parse_args(["--backend", "ray", "--ray-address", "h:1"])
    assert (a.backend, a.ray_address) == ("ray", "h:1")
    assert bench.build_parser().parse_args([]).backend == "process"
    assert bench.main(["--backend", "dask", "--no-paper"]) == 2
    assert "--backend 'dask' is invalid" in capsys.readouterr().err


def test_tiny_compare_is_the_same_in_process_and_on_the_pool(tmp_path):
    pooled = _compare(tmp_path / "pool")
    from planners.cli import main

    assert main([*TINY_COMPARE, "--out", str(tmp_path / "one"), "--workers", "1"]) == 0
    assert _strip(json.loads((tmp_path / "one" / "table1.json").read_text())) == pooled


def test_ray_is_imported_by_one_module_and_planners_never_imports_agents():
    import ast

    ray_users, agents_users = [], []
    for folder in ("excav_gym", "planners", "agents", "benchmarks"):
        for f in (ROOT / folder).rglob("*.py"):
            tree = ast.parse(f.read_text())
            for node in ast.walk(tree):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                         [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                         else [])
                if any(n == "ray" or n.startswith("ray.") for n in names):
                    ray_users.append(str(f.relative_to(ROOT)))
            if folder == "planners":  # module level only (a worker may import agents lazily)
                for node in tree.body:
                    names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                             [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                    if any(n.split(".")[0] == "agents" for n in names):
                        agents_users.append(str(f.relative_to(ROOT)))
    assert sorted(set(ray_users)) == ["excav_gym/parallel.py"]
    assert agents_users == []


# --------------------------------------------------------------------- Ray
@pytest.mark.slow
def test_one_node_cluster_by_address_runs_the_same_sweep(tmp_path):
    """``ray start --head`` on a free port, a tiny ``compare`` and a two-seed
    ``agents.seeds`` (a stand-in train.py) on it by address, ``ray stop`` whatever happens."""
    pytest.importorskip("ray")
    from tests.test_seeds import FAKE_TRAIN

    ray_cli = shutil.which("ray") or os.path.join(os.path.dirname(sys.executable), "ray")
    port = _free_port()
    address = f"127.0.0.1:{port}"
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    try:
        start = subprocess.run([ray_cli, "start", "--head", f"--port={port}", "--num-cpus=2",
                                "--include-dashboard=false", "--disable-usage-stats"],
                               capture_output=True, text=True, timeout=180, env=env)
        assert start.returncode == 0, start.stderr[-2000:]
        on_ray = _compare(tmp_path / "ray", "--backend", "ray", "--ray-address", address)
        script = tmp_path / "fake_train.py"
        script.write_text(FAKE_TRAIN)
        from agents.seeds import run_seeds

        seeds = run_seeds([0, 1], tmp_path / "seeds", ["--timesteps", "5"], workers=2,
                          backend="ray", address=address, script=script, progress=False)
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120, env=env)
    assert on_ray == _compare(tmp_path / "process")
    assert seeds["complete"] == [0, 1] and seeds["backend"] == "ray"
