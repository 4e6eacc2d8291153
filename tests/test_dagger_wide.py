"""DAgger from train.py on the wider terrain family (issue 16): rounds counted in env steps."""

from __future__ import annotations

import json

from agents.cli import build_config, parser

TINY = """\
algo: sac
warmstart: bc+demos
timesteps: 200
checkpoint_every: 200
train_terrains: [wide]
algo_kwargs: {batch_size: 32, buffer_size: 5000, policy_kwargs: {net_arch: [16]}}
demos: {episodes: 2, workers: 1, seed: 0}
bc: {epochs: 2, critic_steps: 10, freeze_steps: 50, dagger_episodes: 2, dagger_beta: 0.0}
eval: {episodes: 1, terrains: [flat], every: 0, plot_paths: 0}
"""


def test_cli_dagger_rounds_on_wide(tmp_path) -> None:
    from agents import demos as demos_mod
    from agents.train import execute, prepare

    (tmp_path / "c.yaml").write_text(TINY)
    cfg = build_config(parser().parse_args(["--config", str(tmp_path / "c.yaml"),
                                            "--dagger-rounds", "2"]))
    assert cfg.bc.dagger_rounds == 2 and cfg.train_terrains == ("wide",)
    run = tmp_path / "run"
    assert execute(prepare(cfg, run, False), evaluate=False) == 0
    log = json.loads((run / "warmstart.json").read_text())["dagger"]
    assert [e["round"] for e in log] == [0, 1]
    assert all(e["policy_episodes"] == 2 and e["env_steps"] > 0 for e in log)
    assert log[1]["env_steps_total"] == log[0]["env_steps"] + log[1]["env_steps"]
    demos = demos_mod.load(run / "demos.npz")
    labels = demos_mod.load(run / "dagger_labels.npz")
    assert len(labels) - len(demos) == log[1]["env_steps_total"]  # every visited state labelled
