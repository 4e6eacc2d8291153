"""python -m agents.seeds: one train.py run folder per seed, a crashed seed loses nothing
else, a second call continues, IQM + CI over the complete seeds; bad input: one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from agents import seeds as S

ROOT = Path(__file__).resolve().parents[1]

FAKE_TRAIN = '''\
"""A stand-in for train.py: a run folder whose evaluation depends on the seed; it
crashes (a leftover without a checkpoint) while DIR/crash<N> exists."""
import argparse, json, sys
from pathlib import Path

p = argparse.ArgumentParser()
p.add_argument("--seed", type=int, default=None)
p.add_argument("--out", type=Path)
p.add_argument("--resume", action="store_true")
p.add_argument("--timesteps", type=int, default=None)
a = p.parse_args()
out = a.out
with open(out.parent / "calls.txt", "a") as f:
    f.write(f"{out.name} {'resume' if a.resume else 'fresh'} {a.timesteps}\\n")
seed = int(out.name[4:])
out.mkdir(parents=True, exist_ok=True)
if (out.parent / f"crash{seed}").exists():
    (out / "status.json").write_text(json.dumps({"state": "running"}))
    sys.exit(3)
(out / "config.yaml").write_text(f"seed: {seed}\\n")
(out / "checkpoints").mkdir(exist_ok=True)
(out / "checkpoints" / "latest.json").write_text("{}")
(out / "evaluation").mkdir(exist_ok=True)
row = {"success_rate": 0.5 + 0.1 * seed, "mean_cost": 0.01 * seed, "kbf": 2.0,
       "excavated_vs_target": 1.0}
rows = [{"agent": a_, "terrain": "all", **row} for a_ in ("planner", "td3+bc+demos")]
(out / "evaluation" / "results.json").write_text(json.dumps({"rows": rows}))
(out / "status.json").write_text(json.dumps({"state": "complete"}))
'''


@pytest.fixture
def fake(tmp_path):
    script = tmp_path / "fake_train.py"
    script.write_text(FAKE_TRAIN)
    return script


def _calls(out: Path) -> list[str]:
    return (out / "calls.txt").read_text().split("\n")[:-1]


def test_a_crashed_seed_loses_nothing_else_and_a_second_call_continues(tmp_path, fake):
    out = tmp_path / "seeds"
    out.mkdir()
    (out / "crash1").touch()
    data = S.run_seeds([0, 1, 2], out, ["--timesteps", "7"], workers=2, script=fake,
                       progress=False)
    assert (data["complete"], data["failed"]) == ([0, 2], [1])
    assert data["runs"]["1"]["returncode"] == 3 and (out / "logs" / "seed1.log").is_file()
    assert sorted(_calls(out)) == ["seed0 fresh 7", "seed1 fresh 7", "seed2 fresh 7"]
    rows = {r["agent"]: r for r in json.loads((out / "seeds.json").read_text())["rows"]}
    assert rows["td3+bc+demos"]["seeds"] == 2
    assert rows["td3+bc+demos"]["success_rate"]["iqm"] == pytest.approx(0.6)
    md = (out / "seeds.md").read_text()
    assert "2 of 3 seeds" in md and "Not complete: seed 1 (exit 3" in md

    (out / "crash1").unlink()
    (out / "calls.txt").unlink()
    data = S.run_seeds([0, 1, 2], out, ["--timesteps", "7"], script=fake, progress=False)
    assert data["failed"] == [] and data["runs"]["0"]["before"] == "complete"
    assert _calls(out) == ["seed1 fresh 7"]  # complete seeds skipped, the leftover moved
    assert (out / "seed1.crashed-1" / "status.json").is_file()
    s = json.loads((out / "seeds.json").read_text())["rows"][1]["success_rate"]
    assert s["iqm"] == pytest.approx(0.6) and s["ci_lo"] is not None  # 3 seeds: a CI

    (out / "seed2" / "status.json").write_text('{"state": "running"}')  # stopped midway
    (out / "calls.txt").unlink()
    S.run_seeds([0, 1, 2], out, ["--timesteps", "7"], script=fake, progress=False)
    assert _calls(out) == ["seed2 resume None"]  # continued from its checkpoint


def test_bad_input_is_one_line(tmp_path, capsys):
    cases = [(["--seeds", "0,0"], "--seeds '0,0' is invalid"),
             (["--seeds", "a"], "--seeds 'a' is invalid"),
             (["--seeds", "0", "--seed", "3"], "--seed is set per seed"),
             (["--seeds", "0", "--resume"], "--resume is set per seed"),
             (["--seeds", "0", "--workers", "0"], "--workers 0 is invalid"),
             (["--seeds", "0", "--backend", "dask"], "--backend 'dask' is invalid"),
             (["--seeds", "0", "--timesteps", "0"], "--timesteps=0 is invalid")]
    for argv, msg in cases:
        assert S.main([*argv, "--out", str(tmp_path / "x")]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert msg in err and "\n" not in err, err
    with pytest.raises(SystemExit) as e:  # an unknown train.py option: argparse's one line
        S.main(["--seeds", "0", "--out", str(tmp_path / "x"), "--no-such"])
    assert e.value.code == 2 and "unrecognized arguments: --no-such" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_two_real_tiny_seeds_give_two_run_folders_and_an_aggregate(tmp_path):
    from tests.test_train import TINY

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY)
    out = tmp_path / "seeds"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    p = subprocess.run([sys.executable, "-m", "agents.seeds", "--seeds", "0,1", "--out", str(out),
                        "--config", str(cfg), "--workers", "2"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, (p.stdout + p.stderr)[-3000:]
    for s in (0, 1):
        status = json.loads((out / f"seed{s}" / "status.json").read_text())
        assert status["state"] == "complete"
        assert f"seed: {s}" in (out / f"seed{s}" / "config.yaml").read_text()
    data = json.loads((out / "seeds.json").read_text())
    assert data["complete"] == [0, 1] and {r["agent"] for r in data["rows"]} >= {"planner"}
    assert "| agent | terrain | seeds |" in p.stdout
