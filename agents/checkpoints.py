"""Atomic checkpoints of a run: the model (and replay buffer) plus a manifest.

Every file goes through :func:`excav_gym.fileio.atomic_write` (a temporary file moved into
place), so an interrupted write never leaves a truncated checkpoint; the manifest
``checkpoints/latest.json`` is replaced last and names the newest complete checkpoint.
:func:`latest` validates it (``ValueError`` naming a missing or corrupt file), which is
what ``--resume`` reads. :func:`new_run_dir`, :func:`check_resumable` and
:func:`check_fresh` are the run-folder rules every training job shares.
"""

from __future__ import annotations

import json
import signal
import time
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from excav_gym.fileio import atomic_write, write_json_atomic

CKPT_DIR = "checkpoints"
MANIFEST = "latest.json"
KEEP = 2


def save_model(model, path: Path) -> Path:
    """Save the SB3 ``model`` to ``path`` atomically."""
    return atomic_write(path, model.save)


def check_model_file(path: Path) -> Path:
    """``ValueError`` naming ``path`` unless it is a readable SB3 model archive."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint {path} does not exist")
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            bad = z.testzip()
    except (zipfile.BadZipFile, OSError) as err:
        raise ValueError(f"checkpoint {path} is corrupt: {err}") from None
    if bad is not None or "data" not in names or "policy.pth" not in names:
        raise ValueError(f"checkpoint {path} is corrupt: not a complete SB3 model archive")
    return path


def save_checkpoint(model, run_dir: Path, steps: int, extra: dict | None = None) -> dict:
    """Write the model (and replay buffer, for off-policy learners) for ``steps`` and
    point the manifest at them; older checkpoints beyond the newest ``KEEP`` go."""
    d = Path(run_dir) / CKPT_DIR
    stem = f"step_{int(steps):09d}"
    model_path = save_model(model, d / f"{stem}.zip")
    entry = {"steps": int(steps), "model": model_path.name, "replay": None,
             "time": time.strftime("%Y-%m-%d %H:%M:%S"), **(extra or {})}
    if getattr(model, "replay_buffer", None) is not None:
        from stable_baselines3.common.save_util import save_to_pkl

        rp = atomic_write(d / f"{stem}_replay.pkl", lambda f: save_to_pkl(f, model.replay_buffer))
        entry["replay"] = rp.name
    write_json_atomic(d / MANIFEST, entry)
    _prune(d, keep={entry["model"], entry["replay"]})
    return entry


def _prune(d: Path, keep: set) -> None:
    models = sorted(d.glob("step_*.zip"))
    for old in models[:-KEEP]:
        if old.name in keep:
            continue
        old.unlink(missing_ok=True)
        (d / old.name.replace(".zip", "_replay.pkl")).unlink(missing_ok=True)


def latest(run_dir: Path) -> dict:
    """The newest checkpoint of ``run_dir`` (validated): the manifest with absolute
    ``model``/``replay`` paths."""
    d = Path(run_dir) / CKPT_DIR
    m = d / MANIFEST
    if not m.is_file():
        raise ValueError(f"no checkpoint to resume from: {m} does not exist")
    try:
        entry = json.loads(m.read_text())
        steps = int(entry["steps"])
        model = d / str(entry["model"])
        replay = d / str(entry["replay"]) if entry.get("replay") else None
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"checkpoint manifest {m} is corrupt: {err}") from None
    check_model_file(model)
    if replay is not None:
        if not replay.is_file():
            raise ValueError(f"checkpoint replay buffer {replay} does not exist")
        try:
            with open(replay, "rb") as f:
                head = f.read(2)
        except OSError as err:
            raise ValueError(f"checkpoint replay buffer {replay} is unreadable: {err}") from None
        if len(head) < 2 or head[:1] != b"\x80":  # a pickle (protocol >= 2) starts so
            raise ValueError(f"checkpoint replay buffer {replay} is corrupt")
    return {**entry, "steps": steps, "model": model, "replay": replay}


def new_run_dir(name: str, root: Path = Path("runs")) -> Path:
    """A run folder ``root/name-<date>-<time>`` that does not exist yet (``-1``, ``-2``, ...
    appended when it does)."""
    base = root / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    d, k = base, 1
    while d.exists():
        d, k = Path(f"{base}-{k}"), k + 1
    return d


def check_resumable(out: Path | None) -> Path:
    """``out`` when ``--resume`` can continue it; ``ValueError`` (one line) otherwise."""
    if out is None:
        raise ValueError("--resume needs --out RUN_DIR (the run folder to continue)")
    if not (out / "config.yaml").is_file():
        raise ValueError(f"cannot resume {out}: it is not a run folder (no config.yaml)")
    return out


def check_fresh(run_dir: Path) -> Path:
    """``run_dir`` when a new run may be written there (absent or empty)."""
    if run_dir.exists() and (not run_dir.is_dir() or any(run_dir.iterdir())):
        raise ValueError(f"output folder {run_dir} already exists and is not empty: use "
                         "--resume to continue it, or a new --out")
    return run_dir



def _raise_interrupt(signum, frame):  # noqa: ARG001 -- SIGTERM stops like Ctrl-C
    raise KeyboardInterrupt


@contextmanager
def stop_signals() -> Iterator[None]:
    """Inside: SIGINT and SIGTERM raise ``KeyboardInterrupt`` (a training loop's cue to save a
    checkpoint), also in a process started in the background, where the shell leaves SIGINT
    ignored and Python never installs its handler; the previous handlers come back after."""
    old = (signal.signal(signal.SIGINT, signal.default_int_handler),
           signal.signal(signal.SIGTERM, _raise_interrupt))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])
