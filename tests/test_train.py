"""train.py end to end in subprocesses: a tiny run, --resume, Ctrl-C, and bad input."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

TINY = """\
algo: sac
warmstart: bc+demos
timesteps: 300
checkpoint_every: 150
algo_kwargs:
  batch_size: 32
  buffer_size: 5000
  policy_kwargs: {net_arch: [32, 32]}
demos: {episodes: 2, workers: 1, seed: 0}
bc: {epochs: 3, critic_steps: 20, freeze_steps: 100, reg_alpha: 2.5}
eval: {episodes: 1, terrains: [flat, random], every: 150, curve_episodes: 1, plot_paths: 1}
train_terrains: [flat]
"""


def train(*args, timeout=300, **kw):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, str(ROOT / "train.py"), *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, env=env, **kw)


def tree_digest(folder: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        h.update(str(p.relative_to(folder)).encode())
        if p.is_file():
            h.update(p.read_bytes())
            h.update(str(p.stat().st_mtime_ns).encode())
    return h.hexdigest()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    base = tmp_path_factory.mktemp("train")
    cfg = base / "tiny.yaml"
    cfg.write_text(TINY)
    run = base / "run"
    r = train("--config", cfg, "--out", run)
    assert r.returncode == 0, r.stderr[-3000:]
    return {"base": base, "cfg": cfg, "run": run, "stdout": r.stdout}


def test_tiny_run_produces_a_complete_run_folder(tiny):
    run = tiny["run"]
    for name in ("config.yaml", "command.txt", "command.json", "status.json", "demos.npz",
                 "warmstart.json", "warmstart_model.zip", "final_model.zip", "best_model.zip",
                 "learning_curve.json", "checkpoints/latest.json", "evaluation/results.json",
                 "evaluation/results.md", "evaluation/learning_curve.png"):
        assert (run / name).is_file(), name
    assert list((run / "logs").glob("session0/progress.csv"))
    assert list((run / "evaluation").glob("paths_*.png"))
    status = json.loads((run / "status.json").read_text())
    assert status["state"] == "complete" and status["steps"] == 300
    assert "train.py" in (run / "command.txt").read_text()
    assert "timesteps: 300" in (run / "config.yaml").read_text()
    res = json.loads((run / "evaluation" / "results.json").read_text())
    agents = {r["agent"] for r in res["rows"]}
    assert "planner" in agents and "sac+bc+demos" in agents
    held = {r["terrain"] for r in res["rows"] if r["held_out"]}
    assert held == {"random"}
    assert "| agent |" in tiny["stdout"] and "planner" in tiny["stdout"]
    curve = json.loads((run / "learning_curve.json").read_text())
    assert [p["steps"] for p in curve] == [0, 150, 300]
    assert not list(run.rglob("*.tmp"))


def test_run_folder_config_holds_env_and_expert_and_round_trips(tiny):
    import yaml

    from agents.config import TrainConfig, load, to_dict
    from excav_gym.config_loader import from_dict
    from excav_gym.envs.config import EnvConfig

    stored = tiny["run"] / "config.yaml"
    data = yaml.safe_load(stored.read_text())
    assert data["env"] == to_dict(EnvConfig()) and data["env"]["task"]["soil"]
    assert data["expert"] == to_dict(TrainConfig().expert)
    cfg = load(stored)
    assert cfg == load(tiny["cfg"])  # the resolved form of what was asked for
    assert cfg.env == EnvConfig() and from_dict(TrainConfig, to_dict(cfg)) == cfg


def test_resume_continues_from_the_latest_checkpoint(tiny):
    run = tiny["base"] / "resumed"
    shutil.copytree(tiny["run"], run)
    r = train("--resume", "--out", run, "--timesteps", 450)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "resuming" in r.stdout and "at step 300" in r.stdout
    status = json.loads((run / "status.json").read_text())
    assert status["state"] == "complete" and status["steps"] == 450
    assert (run / "logs" / "session1").is_dir()
    assert len(json.loads((run / "command.json").read_text())) == 2
    assert json.loads((run / "checkpoints" / "latest.json").read_text())["steps"] == 450
    assert "timesteps: 450" in (run / "config.yaml").read_text()


def test_ctrl_c_saves_a_checkpoint_and_exits_cleanly(tiny):
    run = tiny["base"] / "interrupted"
    cfg = tiny["base"] / "long.yaml"
    cfg.write_text(TINY.replace("timesteps: 300", "timesteps: 100000")
                   .replace("checkpoint_every: 150", "checkpoint_every: 100000")
                   .replace("every: 150", "every: 0"))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # started with SIGINT ignored, as a shell leaves a background job (`python train.py &`):
    # train.py must still stop on it
    p = subprocess.Popen([sys.executable, str(ROOT / "train.py"), "--config", str(cfg), "--out",
                          str(run), "--demos", str(tiny["run"] / "demos.npz")], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    manifest = run / "checkpoints" / "latest.json"
    deadline = time.time() + 120
    while not manifest.is_file() and time.time() < deadline and p.poll() is None:
        time.sleep(0.5)
    time.sleep(4.0)  # into the RL loop
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err[-2000:]
    assert "Traceback" not in err
    entry = json.loads(manifest.read_text())
    assert entry["phase"] == "interrupted" and entry["steps"] > 0
    assert json.loads((run / "status.json").read_text())["state"] == "interrupted"
    assert "--resume" in out


@pytest.mark.parametrize(
    "args, message",
    [
        (["--algo", "dqn"], "invalid choice: 'dqn'"),
        (["--warmstart", "magic"], "invalid choice: 'magic'"),
        (["--timesteps", "0"], "--timesteps=0 is invalid"),
        (["--timesteps", "-5"], "--timesteps=-5 is invalid"),
        (["--timesteps", "many"], "invalid int value"),
        (["--algo", "ppo", "--warmstart", "demos"], "needs an off-policy algorithm"),
        (["--demos", "{base}/missing.npz"], "missing.npz does not exist"),
        (["--demos", "{base}/corrupt.npz"], "corrupt.npz is corrupt"),
        (["--config", "{base}/bad.yaml"], "unknown key 'bc.epochz'"),
        (["--out", "{run}"], "already exists"),
        (["--resume", "--out", "{base}/nowhere"], "not a run folder"),
        (["--resume", "--out", "{base}/broken"], "is corrupt"),
        (["--resume", "--out", "{run}", "--algo", "td3"], "cannot change on --resume"),
    ],
)
def test_bad_input_exit_2_one_line_and_runs_untouched(tiny, args, message):
    base, run = tiny["base"], tiny["run"]
    (base / "corrupt.npz").write_bytes(b"\x00garbage")
    (base / "bad.yaml").write_text("bc:\n  epochz: 3\n")
    broken = base / "broken"
    if not broken.exists():
        shutil.copytree(run, broken)
        latest = json.loads((broken / "checkpoints" / "latest.json").read_text())
        (broken / "checkpoints" / latest["model"]).write_bytes(b"not a zip")
    before = {d: tree_digest(d) for d in (run, broken)}
    args = [a.format(base=base, run=run) for a in args]
    r = train(*args, "--out", base / "new_run") if "--out" not in args else train(*args)
    assert r.returncode == 2, (r.stdout[-500:], r.stderr[-1500:])
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "pybullet build time" not in ln
             and not ln.startswith("argv[0]")]
    assert len(lines) == 1, r.stderr
    assert message in lines[0]
    assert "Traceback" not in r.stderr
    assert not (base / "new_run").exists()
    assert {d: tree_digest(d) for d in (run, broken)} == before


def _scalars(folder: Path) -> dict[str, list[float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out: dict[str, list[float]] = {}
    for f in sorted(folder.rglob("events.out.tfevents.*")):
        acc = EventAccumulator(str(f))
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            out.setdefault(tag, []).extend(e.value for e in acc.Scalars(tag))
    return out


def test_run_folder_has_tensorboard_events_with_the_env_metrics(tiny):
    pytest.importorskip("tensorboard")
    logs = tiny["run"] / "logs" / "session0"
    assert list(logs.glob("events.out.tfevents.*")), "no TensorBoard event file"
    tags = _scalars(logs)
    keys = ["success", "cost", *(f"cost_rule{k}" for k in range(1, 9)), "kbf",
            "excavated_volume"]
    for k in keys:
        assert f"env/{k}" in tags, (k, sorted(tags))
    assert all(v in (0.0, 1.0) or 0.0 < v < 1.0 for v in tags["env/success"])
    total = tags["env/cost"][-1]
    parts = sum(tags[f"env/cost_rule{k}"][-1] for k in range(1, 9))
    assert total == pytest.approx(parts, rel=1e-5, abs=1e-6)
    assert tags["env/episodes"][-1] >= 1
    assert any(t.startswith("train/") for t in tags)  # SB3's own beside the env's
    header = (logs / "progress.csv").read_text().splitlines()[0]
    assert "env/cost_rule8" in header  # the CSV holds them too
