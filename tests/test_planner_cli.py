"""The planner command line, run as a user would: ``python -m planners plan ...``.

docs/design.md section 4: exit 0 with a plan that satisfies every constraint, 3 when none was found
(the JSON still written, with the reason), 2 for a bad request (one line on stderr, no
traceback).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from excav_gym.config import JOINT_NAMES
from excav_gym.rules import RULES

ROOT = Path(__file__).resolve().parents[1]

GOOD = ["--terrain", "flat:0", "--start-x", "0.6", "--kbf", "2,2.25", "--objective", "length"]
"""A request the planner solves (one of the paper's conditions)."""


def run_cli(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env.setdefault("MPLBACKEND", "Agg")
    return subprocess.run(
        [sys.executable, "-m", "planners", *args], cwd=ROOT, env=env, capture_output=True,
        text=True, timeout=timeout,
    )


def with_option(option: str, value: str) -> list[str]:
    """``GOOD`` with ``option`` replaced by (or extended with) ``value``."""
    args = list(GOOD)
    if option in args:
        args[args.index(option) + 1] = value
    else:
        args += [option, value]
    return args


def test_success_writes_plan_and_plot(tmp_path):
    out, png = tmp_path / "plan.json", tmp_path / "plot" / "plan.png"
    p = run_cli("plan", *GOOD, "--out", str(out), "--plot", str(png))
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    assert "success" in p.stdout

    d = json.loads(out.read_text())
    assert d["status"] == "success"
    assert d["method"] == "one-stage" and d["objective"] == "length"
    assert d["request"]["terrain"] == "flat:0"
    assert d["request"]["kbf"] == [2.0, 2.25]
    assert d["joint_names"] == list(JOINT_NAMES)
    assert 2.0 <= d["kbf"] <= 2.25
    assert d["max_violation"] <= 1e-3
    t = np.asarray(d["samples"]["t"])
    assert t.size >= 200 and t[0] == 0.0 and t[-1] == pytest.approx(d["duration"])
    assert np.asarray(d["samples"]["tip"]).shape == (t.size, 3)
    assert np.asarray(d["samples"]["heading"]).shape == (t.size, 3)
    assert np.asarray(d["knots"]["q"]).shape[1] == 6
    assert abs(d["samples"]["tip"][0][0] - 0.6) <= 0.005

    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(q.name for q in tmp_path.rglob("*")) == ["plan.json", "plan.png", "plot"]


BAD = [
    ("--kbf", "2,1", "kbf"),
    ("--kbf", "0,1", "kbf"),
    ("--kbf", "a,b", "kbf"),
    ("--start-x", "2.5", "start_x"),
    ("--vmax", "0", "vmax"),
    ("--vmax", "-1", "vmax"),
    ("--objective", "foo", "objective"),
    ("--method", "foo", "method"),
    ("--terrain", "nosuch.npz", "nosuch.npz"),
    ("--terrain", "bogus:1", "bogus"),
    ("--finish-time", "1000", "finish_time"),
]


@pytest.mark.parametrize("option,value,word", BAD, ids=[f"{o}={v}" for o, v, _ in BAD])
def test_bad_request_exits_2_with_one_line(tmp_path, option, value, word):
    out = tmp_path / "plan.json"
    p = run_cli("plan", *with_option(option, value), "--out", str(out))
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip("\n").split("\n")
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("error:")
    assert word in lines[0], lines[0]
    assert not out.exists()


def test_unwritable_output_exits_2_with_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    p = run_cli("plan", *GOOD, "--out", str(blocker / "plan.json"))
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip("\n").split("\n")) == 1, p.stderr


def test_missing_required_argument_exits_2(tmp_path):
    p = run_cli("plan", "--terrain", "flat:0", "--out", str(tmp_path / "x.json"))
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip("\n").split("\n")) == 1, p.stderr


def test_infeasible_request_exits_3_and_writes_the_reason(tmp_path):
    out = tmp_path / "plan.json"
    p = run_cli("plan", *with_option("--kbf", "40,41"), "--starts", "2", "--out", str(out))
    assert p.returncode == 3, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    d = json.loads(out.read_text())
    assert d["status"] == "infeasible"
    msg = d["message"]
    assert msg and "\n" not in msg
    names = (*RULES, "kbf", "start", "velocity", "acceleration", "positions", "clearance",
             "joint", "limit", "reach")
    assert any(n in msg for n in names), msg
    assert d["request"]["kbf"] == [40.0, 41.0]
    assert d["joint_names"] == list(JOINT_NAMES)


# ------------------------------------------------------------------ registry and imports
def test_method_registry_is_one_lazy_table():
    from planners.methods import METHODS, get_method

    assert list(METHODS) == ["one-stage", "one-stage-warm", "two-stage", "two-stage-length",
                             "three-phase"]
    assert METHODS["two-stage"].requires == ("toppra",)
    assert METHODS["two-stage-length"].requires == ("toppra",)
    assert get_method("three-phase").__module__ == "planners.baselines.three_phase"
    assert get_method("one-stage-warm").__name__ == "plan_warm"
    assert get_method("two-stage-length").__module__ == "planners.two_stage_length"
    with pytest.raises(ValueError, match="unknown; allowed: one-stage, one-stage-warm, three-phase, "
                                         "two-stage, two-stage-length"):
        get_method("four-phase")


def test_missing_optional_dependency_names_method_and_package(monkeypatch, tmp_path, capsys):
    from planners.cli import main
    from planners.methods import MethodUnavailable, get_method

    monkeypatch.setitem(sys.modules, "toppra", None)  # "import toppra" now fails
    monkeypatch.delitem(sys.modules, "planners.baselines.two_stage", raising=False)
    with pytest.raises(MethodUnavailable, match="method 'two-stage' needs the optional package "
                                                "'toppra'"):
        get_method("two-stage")
    rc = main(["plan", *GOOD, "--method", "two-stage", "--out", str(tmp_path / "p.json")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "'toppra'" in err and "two-stage" in err, err
    assert get_method("one-stage").__module__ == "planners.one_stage"  # the others still load


@pytest.mark.parametrize("args,word", [
    (["--threads", "many"], "threads"),
    (["--method", "one-stage-warm", "--solver", "ipopt", "--objective", "time"], "ipopt"),
])
def test_bad_threads_or_method_solver_pair_exits_2_with_one_line(tmp_path, capsys, args, word):
    from planners.cli import main

    argv = list(GOOD)
    for opt, val in zip(args[::2], args[1::2], strict=True):
        argv = argv[: argv.index(opt)] + argv[argv.index(opt) + 2 :] if opt in argv else argv
        argv += [opt, val]
    rc = main(["plan", *argv, "--out", str(tmp_path / "p.json")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and word in err, err
    assert not (tmp_path / "p.json").exists()


def test_help_imports_no_planner_machinery():
    code = (
        "import sys, planners.cli as c; c.build_parser().format_help(); "
        "print(' '.join(sorted(sys.modules)))"
    )
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    loaded = set(p.stdout.split())
    heavy = {"numpy", "scipy", "toppra", "matplotlib", "threadpoolctl", "excav_gym",
             "planners.one_stage", "planners.problem", "planners.baselines",
             "planners.compare.run"}
    assert not heavy & loaded, heavy & loaded


def _module_imports(path: Path, name: str) -> set[str]:
    """Modules of ``planners`` that ``path`` (module ``name``) imports when it is executed
    (top level only, ``TYPE_CHECKING`` blocks skipped), with every package on the way."""
    import ast

    out: set[str] = set()
    direct: set[str] = set()

    def add(dotted: str) -> None:
        parts = dotted.split(".")
        out.update(".".join(parts[: i + 1]) for i in range(len(parts)))
        direct.add(dotted)

    def visit(stmts) -> None:
        for st in stmts:
            if isinstance(st, ast.If) and "TYPE_CHECKING" in ast.unparse(st.test):
                continue
            if isinstance(st, ast.Import):
                for a in st.names:
                    add(a.name)
            elif isinstance(st, ast.ImportFrom) and st.module and st.level == 0:
                add(st.module)
                for a in st.names:
                    sub = f"{st.module}.{a.name}"
                    if (ROOT / Path(*sub.split("."))).with_suffix(".py").exists() or (
                        ROOT / Path(*sub.split(".")) / "__init__.py"
                    ).exists():
                        add(sub)
            elif isinstance(st, ast.If | ast.Try):
                visit(st.body)
                visit(getattr(st, "orelse", []))
                for h in getattr(st, "handlers", []):
                    visit(h.body)

    visit(ast.parse(path.read_text()).body)
    # a module's own packages are initialised (and in sys.modules) before it runs: only a
    # direct "from <own package> import x" needs one of them finished
    parents = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
    out = (out - parents) | (direct & parents)
    return {m for m in out if m.startswith("planners") and m != name}


def test_planners_has_no_import_cycle():
    graph = {}
    for f in (ROOT / "planners").rglob("*.py"):
        rel = f.relative_to(ROOT).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        graph[name] = _module_imports(f, name)
    state: dict[str, int] = {}

    def walk(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            assert state.get(d) != 1, "import cycle: " + " -> ".join([*stack, m, d])
            if d not in state:
                walk(d, [*stack, m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            walk(m, [])
    assert "planners.problem" in graph["planners.one_stage"]
    assert "planners.one_stage" not in set().union(*(graph[m] for m in graph if "baselines" in m))
