"""Ray for demonstration collection: a one-node cluster started here, connected to by
address, runs a small collection (the same demonstrations as in-process); bad input."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys

import numpy as np
import pytest

from agents import demos


def test_backend_is_checked_and_ray_missing_is_one_error(monkeypatch):
    with pytest.raises(ValueError, match="backend='dask' is invalid; allowed: process, ray"):
        demos.collect(1, backend="dask")
    from agents.config import DemoConfig

    with pytest.raises(ValueError, match="demos.backend='dask' is invalid"):
        DemoConfig(backend="dask")
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ValueError, match=r"--backend ray needs the package ray"):
        demos.collect(1, kinds=("flat",), backend="ray", progress=False)


def test_cli_ray_flags_reach_the_config():
    from agents.cli import build_config, parser

    cfg = build_config(parser().parse_args(["--backend", "ray", "--ray-address", "h:1"]))
    assert (cfg.demos.backend, cfg.demos.ray_address) == ("ray", "h:1")
    assert build_config(parser().parse_args([])).demos.backend == "process"  # the default
    with pytest.raises(ValueError, match="--ray-address needs --backend ray"):
        build_config(parser().parse_args(["--ray-address", "h:1"]))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_one_node_cluster_by_address_collects_the_same_demos():
    pytest.importorskip("ray")
    ray_cli = shutil.which("ray") or os.path.join(os.path.dirname(sys.executable), "ray")
    port = _free_port()
    start = subprocess.run([ray_cli, "start", "--head", f"--port={port}", "--num-cpus=2",
                            "--include-dashboard=false", "--disable-usage-stats"],
                           capture_output=True, text=True, timeout=180)
    assert start.returncode == 0, start.stderr[-2000:]
    try:
        d = demos.collect(2, seed=0, kinds=("flat",), workers=2, progress=False,
                          backend="ray", ray_address=f"127.0.0.1:{port}")
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120)
    ref = demos.collect(2, seed=0, kinds=("flat",), workers=1, progress=False)
    assert d.n_episodes == 2 and list(d.episode_seeds) == list(ref.episode_seeds)
    for k in ("obs", "actions", "labels", "rewards", "dones"):
        np.testing.assert_array_equal(getattr(d, k), getattr(ref, k), err_msg=k)
