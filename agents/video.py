"""Videos of digs: a policy and the planner side by side on the same seeded task.

:func:`write_videos` renders (``render_mode="rgb_array"``, PyBullet's offscreen camera)
one episode of the policy and one of the planner expert on the same task per terrain
kind, and writes ``<out>/<kind>.mp4``: the policy on the left, the planner on the right
(the shorter episode holds its last frame). ``python -m agents.evaluate --video`` calls
it after the evaluation. Needs ``imageio`` with ``imageio-ffmpeg`` (optional extra
``[video]``; a one-line error naming them otherwise). Gymnasium's ``RecordVideo``
works on the envs directly too (``gym.make(id, render_mode="rgb_array")``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

MISSING = ("videos need the packages imageio and imageio-ffmpeg: pip install imageio "
           "imageio-ffmpeg (or pip install -e '.[video]')")
FPS = 10
"""Frames per second of the videos: the env's control rate (``metadata["render_fps"]``)."""


def _imageio():
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise ValueError(MISSING) from None
    return imageio


def render_env(kind: str, env_cfg=None, residual_scale: float | None = None, expert_cfg=None):
    """``ExcavGym/UR5Dig-v0`` on terrain ``kind`` rendering ``rgb_array`` frames (the
    residual wrapper around it when ``residual_scale`` is given)."""
    import gymnasium as gym

    from agents.envs import ENV_ID, terrain_kwargs

    env = gym.make(ENV_ID, render_mode="rgb_array", **terrain_kwargs((kind,), env_cfg))
    if residual_scale is not None:
        from agents.config import ExpertConfig
        from agents.residual import ResidualExpert

        env = ResidualExpert(env, residual_scale, expert_cfg or ExpertConfig())
    return env


def episode_frames(agent, env, seed: int) -> tuple[list[np.ndarray], dict]:
    """The frames (``[H, W, 3]`` uint8, one after the reset and one per step) and the final
    info of one seeded episode of ``agent`` (``act(obs, first)``) in ``env``."""
    from agents.rollout import rollout

    frames: list[np.ndarray] = []

    def grab(*_):
        frames.append(np.asarray(env.render(), dtype=np.uint8))

    ep = rollout(env, lambda o, first: agent.act(o, first), seed=seed, on_reset=grab,
                 on_step=grab)
    return frames, ep.final_info


def side_by_side(left: list[np.ndarray], right: list[np.ndarray], gap: int = 4) -> list:
    """Frames of ``left`` and ``right`` next to each other (a white ``gap`` between), the
    shorter sequence holding its last frame."""
    if not left or not right:
        raise ValueError("side_by_side needs frames on both sides")
    n = max(len(left), len(right))
    h = max(left[0].shape[0], right[0].shape[0])

    def pad(f):
        return np.pad(f, ((0, h - f.shape[0]), (0, 0), (0, 0)))

    sep = np.full((h, gap, 3), 255, np.uint8)
    return [np.hstack([pad(left[min(i, len(left) - 1)]), sep, pad(right[min(i, len(right) - 1)])])
            for i in range(n)]


def write_mp4(path: Path, frames: list[np.ndarray], fps: int = FPS) -> Path:
    imageio = _imageio()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimwrite(path, frames, fps=fps, macro_block_size=1)
    return path


def write_videos(model, kinds, seed: int, out_dir: Path, env_cfg=None, expert_cfg=None,
                 residual_scale: float | None = None, progress: bool = True) -> list[Path]:
    """``out_dir/<kind>.mp4`` for every kind: ``model`` (deterministic) left, the planner
    expert right, on the task of ``seed``. Returns the files written."""
    from tqdm import tqdm

    from agents.expert import PlannerExpert
    from agents.policy_agent import PolicyAgent

    _imageio()  # fail before rendering anything
    out = []
    for kind in tqdm(list(kinds), desc="videos", unit="kind", disable=not progress):
        env = render_env(kind, env_cfg, residual_scale, expert_cfg)
        policy, _ = episode_frames(PolicyAgent(model, env), env, seed)
        env.close()
        env = render_env(kind, env_cfg)
        planner, _ = episode_frames(PlannerExpert(env, expert_cfg), env, seed)
        env.close()
        out.append(write_mp4(Path(out_dir) / f"{kind}.mp4", side_by_side(policy, planner)))
    return out


def write_gif(path: Path, kind: str = "slope", seed: int = 0, every: int = 2,
              scale: int = 1, fps: int = FPS) -> Path:
    """A GIF of one planner-expert dig on terrain ``kind`` (every ``every``-th frame, each
    frame shrunk by ``scale``), for the README. Needs Pillow (through imageio)."""
    import imageio.v2 as imageio

    from agents.expert import PlannerExpert
    from excav_gym.fileio import atomic_write

    env = render_env(kind)
    frames, _ = episode_frames(PlannerExpert(env), env, seed)
    env.close()
    small = [f[::scale, ::scale] for f in frames[::every]]
    atomic_write(Path(path), lambda f: imageio.mimwrite(f, small, format="GIF",
                                                        duration=every / fps, loop=0))
    return Path(path)


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.video --gif PATH [--kind K] [--seed S]``: the README's dig GIF."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m agents.video", description=main.__doc__)
    p.add_argument("--gif", required=True, help="GIF file to write")
    p.add_argument("--kind", default="slope", help="terrain kind: flat | slope | random")
    p.add_argument("--seed", type=int, default=0, help="task seed")
    args = p.parse_args(argv)
    print(write_gif(Path(args.gif), args.kind, args.seed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
