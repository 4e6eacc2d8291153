"""rl-zoo3: the hyperparameter files shipped in configs/zoo/ are valid for their
algorithms, and ``python -m rl_zoo3.train ... --conf-file configs/zoo/<algo>.yml`` trains."""

from __future__ import annotations

import ast
import importlib.util
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
ZOO = ROOT / "configs" / "zoo"
ENV_ID = "ExcavGym/UR5Dig-v0"
# keys rl-zoo3 consumes itself (not passed to the algorithm's constructor)
ZOO_KEYS = {"n_timesteps", "policy", "n_envs", "env_kwargs", "noise_type", "noise_std",
            "normalize", "env_wrapper", "callback", "frame_stack"}


def _cls(algo: str):
    if algo == "tqc":
        pytest.importorskip("sb3_contrib")
        from sb3_contrib import TQC

        return TQC
    import stable_baselines3 as sb3

    return getattr(sb3, algo.upper())


@pytest.mark.parametrize("algo", ["sac", "td3", "tqc", "ppo"])
def test_zoo_file_is_valid_for_its_algorithm(algo):
    from agents.algos import DEFAULTS

    data = yaml.safe_load((ZOO / f"{algo}.yml").read_text())
    assert list(data) == [ENV_ID]
    hp = data[ENV_ID]
    params = inspect.signature(_cls(algo).__init__).parameters
    for key in hp:
        assert key in ZOO_KEYS or key in params, f"{algo}.yml: {key} is not a {algo} argument"
    assert hp["policy"] == "MlpPolicy" and hp["n_timesteps"] > 0
    assert hp["env_kwargs"] == {"cost_as_penalty": 5.0}  # train.py's training reward
    from excav_gym.envs.dig_env import UR5DigEnv

    assert set(hp["env_kwargs"]) <= set(inspect.signature(UR5DigEnv.__init__).parameters)
    # the zoo's values are the project's defaults (agents.algos.DEFAULTS)
    call = ast.parse(hp["policy_kwargs"], mode="eval").body
    kwargs = {k.arg: ast.literal_eval(k.value) for k in call.keywords}
    assert kwargs == DEFAULTS[algo]["policy_kwargs"]
    for key, value in DEFAULTS[algo].items():
        if key != "policy_kwargs":
            assert hp[key] == value, (algo, key)


def zoo_train(algo: str, log: Path, steps: int, *params: str):
    return subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", ENV_ID,
         "--gym-packages", "excav_gym", "--conf-file", str(ZOO / f"{algo}.yml"),
         "-n", str(steps), "--eval-freq", "-1", "--seed", "0", "--log-folder", str(log),
         "--device", "cpu", "-params", *params],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
        env={**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"})


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="rl_zoo3 not installed")
@pytest.mark.parametrize("algo", ["sac"])
def test_rl_zoo3_trains_on_the_env_with_the_shipped_file(algo, tmp_path):
    r = zoo_train(algo, tmp_path, 300, "learning_starts:100", "batch_size:32")
    assert r.returncode == 0, r.stderr[-3000:]
    (run,) = (tmp_path / algo).glob("ExcavGym-UR5Dig-v0_*")
    model_file = run / "ExcavGym-UR5Dig-v0.zip"
    assert model_file.is_file()
    model = _cls(algo).load(model_file, device="cpu")
    assert model.num_timesteps == 300 and model.batch_size == 32
    assert model.learning_starts == 100 and model.gamma == 0.99
    lines = (run / "0.monitor.csv").read_text().splitlines()[2:]
    assert sum(int(ln.split(",")[1]) for ln in lines) > 0  # episodes of the dig env ran
    saved = yaml.unsafe_load((run / "ExcavGym-UR5Dig-v0" / "config.yml").read_text())
    assert dict(saved)["env_kwargs"] == {"cost_as_penalty": 5.0}  # a file the zoo wrote
