"""The trench job (issue 14): ``train.py --env trench`` trains a dig scheduler on
``ExcavGym/UR5Trench-v0`` and writes a run folder that ``python -m agents.productivity
--policy RUN_DIR`` loads; bad input is one line and exit code 2.

The end-to-end run is tiny (2 procedure episodes on flat terrain, 6 RL cycles, the
``length`` objective: ~1 s a cycle) and ``slow``; the CLI checks are fast.
"""

from __future__ import annotations

import json

import pytest
import yaml

from agents.cli import JOBS
from agents.cli import main as train_main
from agents.trench_config import TrenchTrainConfig, load_config


def _tiny(tmp_path, **over):
    cfg = {"timesteps": 6, "terrain": "flat", "demo_episodes": 2, "eval_every": 3,
           "curve_episodes": 1, "checkpoint_every": 3,
           "bc": {"epochs": 5, "critic_steps": 4, "freeze_steps": 2},
           "algo_kwargs": {"batch_size": 4},
           "env": {"max_cycles": 3, "objective": "length"}, **over}
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_registry_and_defaults():
    assert set(JOBS) >= {"dig", "trench"}
    cfg = TrenchTrainConfig()
    assert cfg.algo == "sac" and cfg.warmstart == "bc+demos" and cfg.env.objective == "length"
    assert load_config("configs/trench.yaml") == cfg  # the shipped file is the defaults


@pytest.mark.parametrize("argv, needle", [
    (["--env", "trench", "--timesteps", "-1"], "--timesteps"),
    (["--env", "trench", "--timesteps", "0", "--warmstart", "none"], "timesteps"),
    (["--env", "trench", "--demo-teacher", "oracle"], "--demo-teacher"),
    (["--env", "trench", "--algo", "crossq"], "--algo"),
    (["--env", "trench", "--algo", "ppo", "--warmstart", "bc+demos"], "off-policy"),
    (["--env", "trench", "--terrain", "cliff"], "--terrain"),
    (["--env", "trench", "--config", "nope.yaml"], "does not exist"),
    (["--env", "trench", "--resume"], "--out"),
    (["--env", "trench", "--demos", "nope.npz"], "does not exist"),
    (["--env", "moon"], "--env"),
])
def test_bad_input_is_one_line(argv, needle, capsys):
    try:
        code = train_main(argv)
    except SystemExit as e:  # argparse errors
        code = e.code
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and needle in err


def test_rollout_teacher_config_is_checked():
    with pytest.raises(ValueError, match="demo_teacher"):
        TrenchTrainConfig(demo_teacher="oracle")
    with pytest.raises(ValueError, match="rollout_kbf 5"):
        TrenchTrainConfig(rollout_kbf=(3.0, 5.0))
    with pytest.raises(ValueError, match="rollout_entry_offsets"):
        TrenchTrainConfig(rollout_entry_offsets=())
    with pytest.raises(ValueError, match="demo_workers"):
        TrenchTrainConfig(demo_workers=0)
    assert TrenchTrainConfig(timesteps=0).timesteps == 0  # the clone only


def test_rollout_candidates_and_first_action():
    """The candidates start with the procedure's own first request, are clipped into the
    entry range without duplicates; FirstThenProcedure plays the candidate on cycle 0 only."""
    import numpy as np

    from agents.trench_config import make_env
    from agents.trench_policy import PaperProcedure
    from agents.trench_rollout import FirstThenProcedure, candidates, rollout_key
    from excav_gym.envs.trench_cycle import TrenchConfig

    cfg = TrenchTrainConfig(terrain="flat", env=TrenchConfig(objective="length"))
    env = make_env(cfg)
    try:
        u = env.unwrapped
        proc = PaperProcedure(env)
        obs, _ = env.reset(seed=0)
        e0 = proc.entry(obs)
        cs = candidates(env, obs, proc, (3.0, 3.5), (0.0, 0.01, 0.02))
        hi = u.cfg.entry_range[1]
        assert cs[0] == (e0, 3.0)
        assert all(x <= hi for x, _ in cs) and len(cs) == len({(round(x, 4), k) for x, k in cs})
        assert (min(e0 + 0.02, hi), 3.5) in cs
        first = u.action_for(0.85, 3.5)
        pol = FirstThenProcedure(first, PaperProcedure(env))
        assert np.array_equal(pol.predict(obs)[0], first)
        later = obs.copy()
        later[u.cfg.profile_points + 1] = 0.1  # one cycle done: it dug at the far end
        later[u.cfg.profile_points - 8: u.cfg.profile_points] = -0.5
        assert np.allclose(pol.predict(later)[0], PaperProcedure(env).predict(later)[0])
    finally:
        env.close()
    a = {"success": True, "cycles": 3, "total_time": 70.0, "cost": 0.0}
    assert rollout_key(a) > rollout_key({**a, "cycles": 4})
    assert rollout_key(a) > rollout_key({**a, "success": False, "cycles": 2})
    assert rollout_key(a) > rollout_key({**a, "total_time": 71.0})


@pytest.mark.slow
def test_rollout_teacher_end_to_end(tmp_path):
    """``demo_teacher: rollout`` with ``timesteps: 0``: the kept episode is the best
    rollout, every rollout is in rollouts.json, model.zip is the clone."""
    import numpy as np

    from agents.trench_demos import load_demos

    p = _tiny(tmp_path, timesteps=0, eval_every=0, demo_episodes=1, demo_teacher="rollout",
              rollout_kbf=[3.0], rollout_entry_offsets=[0.0, 0.01], demo_workers=1)
    out = tmp_path / "run"
    assert train_main(["--env", "trench", "--config", str(p), "--out", str(out)]) == 0
    rep = json.loads((out / "rollouts.json").read_text())
    assert len(rep) == 2 and sum(r["kept"] for r in rep) == 1
    assert sum(r["procedure_first"] for r in rep) == 1
    kept = next(r for r in rep if r["kept"])
    assert all((r["success"], -r["cycles"]) <= (kept["success"], -kept["cycles"]) for r in rep)
    d = load_demos(out / "demos.npz")
    assert len(d) == kept["cycles"] and d.env_steps == sum(r["cycles"] for r in rep)
    assert np.isclose(d.episode_return[0], kept["return"])
    run = json.loads((out / "run.json").read_text())
    assert run["steps"] == 0 and (out / "model.zip").is_file()


def test_bad_config_key(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text("bc:\n  epochz: 3\n")
    assert train_main(["--env", "trench", "--config", str(p)]) == 2
    err = capsys.readouterr().err
    assert "bc.epochz" in err and len(err.strip().splitlines()) == 1


def test_out_not_empty(tmp_path, capsys):
    (tmp_path / "x").write_text("")
    assert train_main(["--env", "trench", "--out", str(tmp_path)]) == 2
    assert "not empty" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_trains_end_to_end_and_productivity_loads_it(tmp_path, algo):
    from agents.productivity import main as prod_main

    run = tmp_path / "run"
    over = {"algo": algo, "warmstart": "bc" if algo == "ppo" else "bc+demos"}
    if algo == "ppo":
        over["algo_kwargs"] = {"n_steps": 4, "batch_size": 4}
    code = train_main(["--env", "trench", "--config", str(_tiny(tmp_path, **over)),
                       "--out", str(run)])
    assert code == 0
    for name in ("config.yaml", "command.json", "command.txt", "status.json", "demos.npz",
                 "warmstart.json", "warmstart_model.zip", "final_model.zip", "model.zip",
                 "run.json", "learning_curve.json", "checkpoints/latest.json"):
        assert (run / name).is_file(), name
    meta = json.loads((run / "run.json").read_text())
    assert meta["algo"] == algo and meta["env"] == "trench"
    assert meta["env_config"]["objective"] == "length" and meta["steps"] >= 6
    curve_steps = [p["steps"] for p in json.loads((run / "learning_curve.json").read_text())]
    assert meta["deployed_steps"] in curve_steps  # the curve point model.zip holds
    assert json.loads((run / "status.json").read_text())["state"] == "complete"
    assert load_config(run / "config.yaml").algo == algo  # config.yaml reads back
    ws = json.loads((run / "warmstart.json").read_text())
    assert ws["bc"]["losses"][-1] < ws["bc"]["losses"][0]
    out = tmp_path / "eval"
    assert prod_main(["--policy", str(run), "--terrain", "flat", "--episodes", "1",
                      "--max-cycles", "2", "--out", str(out)]) == 0
    doc = json.loads((out / "results.json").read_text())
    assert doc["objective"] == "length" and doc["episodes"][0]["cycles"] <= 2
    # resume: continues from the newest checkpoint to a larger budget
    assert train_main(["--env", "trench", "--resume", "--out", str(run),
                       "--timesteps", "8"]) == 0
    assert json.loads((run / "run.json").read_text())["steps"] >= 8


def test_productivity_rejects_a_foreign_run(tmp_path, capsys):
    from agents.productivity import main as prod_main

    (tmp_path / "run.json").write_text(json.dumps({"algo": "sac", "env": "dig"}))
    (tmp_path / "model.zip").write_bytes(b"")
    assert prod_main(["--policy", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "trench" in err and len(err.strip().splitlines()) == 1


def test_corrupt_demos_file(tmp_path, capsys):
    bad = tmp_path / "demos.npz"
    bad.write_bytes(b"\x00garbage")
    assert train_main(["--env", "trench", "--demos", str(bad), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "corrupt" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_resume_picks_the_job_from_the_run_folder(tmp_path, monkeypatch):
    """``train.py --resume --out DIR`` without ``--env`` continues a trench run as one
    (its ``run.json`` says ``env: trench``); a folder that does not say stays ``dig``."""
    import agents.cli as cli

    (tmp_path / "run.json").write_text(json.dumps({"env": "trench"}))
    assert cli._run_env(["--resume", "--out", str(tmp_path)]) == "trench"
    assert cli._run_env([f"--out={tmp_path}", "--resume"]) == "trench"
    assert cli._run_env(["--resume", "--out", str(tmp_path / "none")]) is None
    seen = []
    monkeypatch.setitem(cli.JOBS, "trench", "tests.test_trench_train:_record_job")
    monkeypatch.setattr(__import__("tests.test_trench_train", fromlist=["x"]), "_SEEN", seen)
    assert cli.main(["--resume", "--out", str(tmp_path)]) == 0
    assert seen and seen[0][1] == "train.py --env trench"


_SEEN: list = []


def _record_job(argv, prog):
    _SEEN.append((argv, prog))
    return 0


def test_selection_key_ranks_completion_then_time_plus_cost():
    from agents.trench_train import selection_key

    fast_dirty = {"success_rate": 1.0, "mean_total_time": 60.0, "mean_cost": 1.0}
    slow_clean = {"success_rate": 1.0, "mean_total_time": 70.0, "mean_cost": 0.0}
    failing = {"success_rate": 0.8, "mean_total_time": 30.0, "mean_cost": 0.0}
    assert selection_key(slow_clean, 25.0) > selection_key(fast_dirty, 25.0)
    assert selection_key(fast_dirty, 0.0) > selection_key(slow_clean, 0.0)
    assert selection_key(fast_dirty, 25.0) > selection_key(failing, 25.0)
