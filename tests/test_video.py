"""Videos: RecordVideo on the dig env ids, and ``python -m agents.evaluate --video``
writing an mp4 per terrain kind (the policy and the planner side by side)."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest

import excav_gym  # noqa: F401

imageio = pytest.importorskip("imageio.v2")
pytest.importorskip("imageio_ffmpeg")

DIG_IDS = [k for k, s in gym.registry.items()
           if k.startswith("ExcavGym/") and str(s.entry_point).endswith("dig_env:UR5DigEnv")]


def _frames(path):
    return imageio.mimread(path, memtest=False)


def test_every_dig_id_is_registered_here():
    assert len(DIG_IDS) >= 5 and "ExcavGym/UR5Dig-v0" in DIG_IDS


@pytest.mark.parametrize("env_id", DIG_IDS)
def test_record_video_works_on_the_env_id(env_id, tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make(env_id, render_mode="rgb_array", render_width=160,
                               render_height=120), str(tmp_path / "v"),
                      episode_trigger=lambda e: True,
                      disable_logger=True)
    env.reset(seed=0)
    for _ in range(4):
        env.step(np.zeros(4, np.float32))
    env.close()
    (video,) = (tmp_path / "v").glob("*.mp4")
    frames = _frames(video)
    assert len(frames) == 5 and frames[0].shape == (120, 160, 3)
    assert frames[0].std() > 1.0  # a picture, not a blank frame


def test_side_by_side_pads_the_shorter_episode():
    from agents.video import side_by_side

    a = [np.full((4, 3, 3), i, np.uint8) for i in range(3)]
    b = [np.full((5, 2, 3), 100 + i, np.uint8) for i in range(5)]
    out = side_by_side(a, b, gap=1)
    assert len(out) == 5 and out[0].shape == (5, 6, 3)
    assert out[4][0, 0, 0] == 2 and out[4][0, 5, 0] == 104  # left holds its last frame
    assert out[0][4, 0, 0] == 0 and out[0][0, 3, 0] == 255  # padding row, white gap


def test_missing_ffmpeg_is_one_error_naming_it(monkeypatch, tmp_path):
    from agents import video

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(ValueError, match="imageio-ffmpeg"):
        video.write_mp4(tmp_path / "x.mp4", [np.zeros((8, 8, 3), np.uint8)])


def test_evaluate_video_writes_an_mp4_per_terrain_kind(tmp_path, capsys):
    import torch

    from agents import evaluate
    from agents.algos import make_model

    torch.set_num_threads(1)
    env = gym.make("ExcavGym/UR5Dig-v0")
    model = make_model("sac", env, 0, warm=True, overrides={
        "buffer_size": 100, "policy_kwargs": {"net_arch": [8]}})
    model.save(tmp_path / "m.zip")
    env.close()
    out = tmp_path / "eval"
    assert evaluate.main(["--model", str(tmp_path / "m.zip"), "--algo", "sac", "--episodes",
                          "1", "--terrains", "flat,random", "--out", str(out), "--video"]) == 0
    res = __import__("json").loads((out / "results.json").read_text())
    steps = {r["agent"]: r for r in res["rows"] if r["terrain"] == "flat"}
    for kind in ("flat", "random"):
        frames = _frames(out / "videos" / f"{kind}.mp4")
        assert frames[0].shape == (240, 2 * 320 + 4, 3)
        assert len(frames) >= 2
    flat = _frames(out / "videos" / "flat.mp4")
    eps = res["episodes"]
    n_policy = eps["m"][0]["steps"] + 1
    n_planner = eps["planner"][0]["steps"] + 1
    assert len(flat) == max(n_policy, n_planner), (len(flat), n_policy, n_planner, steps)
    assert "videos:" in capsys.readouterr().out


def test_readme_gif_is_a_planner_dig(tmp_path) -> None:
    import imageio.v2 as imageio

    from agents.video import write_gif

    path = write_gif(tmp_path / "dig.gif", kind="flat", seed=1, every=4)
    frames = imageio.mimread(path)
    assert len(frames) >= 5
    assert frames[0].shape[:2] == (240, 320)
    assert any(not np.array_equal(frames[0], f) for f in frames[1:])  # the arm moves
