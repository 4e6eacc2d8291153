"""Several training seeds of one ``train.py`` job, then IQM and bootstrap CI over them.

::

    python -m agents.seeds --seeds 0,1,2 --out runs/seeds [train.py options ...] \\
        [--workers N] [--backend process|ray] [--ray-address HOST:PORT]

Each seed is one ``train.py`` run (a subprocess: ``train.py OPTIONS --seed N --out
DIR/seed<N>`` in this directory, the usual run folder; its output in
``DIR/logs/seed<N>.log``). ``--workers``
seeds run at once, on this machine's process pool or on Ray actors
(:mod:`excav_gym.parallel`; one node, or a file system shared by the nodes). A seed that
crashes is reported and the others go on. Running the same command again continues:
a complete seed folder (``status.json`` ``complete`` with ``evaluation/results.json``) is
skipped, one with a checkpoint is continued (``train.py --resume``), any other leftover
is moved aside to ``seed<N>.crashed-<k>`` and that seed starts again. Finally the
evaluations of the complete seeds are aggregated (:func:`agents.stats.aggregate_runs`:
IQM, stratified-bootstrap 95 % CI for >= 3 seeds) into ``DIR/seeds.json`` and
``DIR/seeds.md``. Exit status 0 when every seed is complete, 1 when some failed (the
others are still aggregated), 2 on bad input (one line).

The ``train.py`` options are checked before anything runs; ``--seed``, ``--out`` and
``--resume`` are this command's, and ``--backend``/``--ray-address`` here choose where the
seeds run (each seed collects its demonstrations on the process pool).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TRAIN = ROOT / "train.py"
PROG = "python -m agents.seeds"
OWN = ("--seed", "--out", "--resume")
"""``train.py`` options this command sets itself."""


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]`` (distinct integers >= 0, at least one)."""
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r} is invalid: distinct integers >= 0 separated by ','")
    return seeds


def seed_state(folder: Path) -> str:
    """``complete`` (skip), ``resume`` (a checkpoint to continue), ``fresh`` (no folder
    or an empty one) or ``stale`` (a leftover without a checkpoint)."""
    if not folder.is_dir() or not any(folder.iterdir()):
        return "fresh"
    try:
        status = json.loads((folder / "status.json").read_text())
    except (OSError, ValueError):
        status = {}
    if status.get("state") == "complete" and (folder / "evaluation" / "results.json").is_file():
        return "complete"
    if (folder / "config.yaml").is_file() and (folder / "checkpoints" / "latest.json").is_file():
        return "resume"
    return "stale"


def _train(job: dict[str, Any]) -> dict[str, Any]:
    """Run one seed's ``train.py`` (in a worker); never raises: a crash is a return code."""
    log = Path(job["log"])
    log.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)}
    t0 = time.perf_counter()
    try:
        with open(log, "a") as f:
            f.write(f"$ {' '.join(job['argv'])}\n")
            f.flush()
            code = subprocess.run([sys.executable, *job["argv"]], cwd=job["cwd"], env=env,
                                  stdout=f, stderr=subprocess.STDOUT).returncode
        error = None
    except OSError as err:
        code, error = None, f"{type(err).__name__}: {err}"
    return {"seed": job["seed"], "mode": job["mode"], "returncode": code, "error": error,
            "wall_s": round(time.perf_counter() - t0, 1)}


def _jobs(seeds: list[int], out: Path, train_args: list[str], script: Path) -> tuple[list, dict]:
    jobs, runs = [], {}
    for s in seeds:
        folder = out / f"seed{s}"
        state = seed_state(folder)
        runs[s] = {"folder": str(folder), "log": str(out / "logs" / f"seed{s}.log"),
                   "before": state}
        if state == "complete":
            continue
        if state == "stale":
            k = 1
            while folder.with_name(f"seed{s}.crashed-{k}").exists():
                k += 1
            folder.rename(folder.with_name(f"seed{s}.crashed-{k}"))
            runs[s]["moved_to"] = str(folder.with_name(f"seed{s}.crashed-{k}"))
        argv = ([str(script), "--resume", "--out", str(folder)] if state == "resume" else
                [str(script), *train_args, "--seed", str(s), "--out", str(folder)])
        jobs.append({"seed": s, "argv": argv, "log": runs[s]["log"], "cwd": os.getcwd(),
                     "mode": "resume" if state == "resume" else "fresh"})
    return jobs, runs


def run_seeds(seeds: list[int], out: Path, train_args: list[str] = (), workers: int = 1,
              backend: str = "process", address: str | None = None,
              script: Path = TRAIN, progress: bool = True) -> dict[str, Any]:
    """Train every seed not yet complete (see the module), aggregate the complete ones;
    returns what ``DIR/seeds.json`` holds."""
    from agents.stats import MIN_SEEDS, aggregate_runs, markdown
    from excav_gym.fileio import write_json_atomic, write_text_atomic
    from excav_gym.parallel import open_pool

    out = Path(out).resolve()  # absolute: a Ray worker's working directory is not this one
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    jobs, runs = _jobs(list(seeds), out, list(train_args), Path(script))
    if jobs:
        with open_pool(backend, min(workers, len(jobs)), _train, address=address) as pool:
            for _, r in pool.imap(jobs):
                runs[r["seed"]].update(r)
                if progress:
                    ok = "ok" if r["returncode"] == 0 else f"FAILED (exit {r['returncode']})"
                    print(f"seed {r['seed']}: {r['mode']} run {ok} in {r['wall_s']:.0f} s; "
                          f"log {runs[r['seed']]['log']}", flush=True)
    results, complete = [], []
    for s in seeds:
        state = seed_state(Path(runs[s]["folder"]))
        runs[s]["state"] = state
        if state == "complete":
            complete.append(s)
            results.append(json.loads(
                (Path(runs[s]["folder"]) / "evaluation" / "results.json").read_text()))
    failed = [s for s in seeds if s not in complete]
    rows = aggregate_runs(results) if results else []
    data = {"seeds": list(seeds), "complete": complete, "failed": failed,
            "train_args": list(train_args), "backend": backend, "ray_address": address,
            "workers": workers, "wall_s": round(time.perf_counter() - t0, 1),
            "runs": {str(s): runs[s] for s in seeds}, "rows": rows}
    write_json_atomic(out / "seeds.json", data)
    md = [f"# {len(complete)} of {len(seeds)} seeds", "",
          f"`{PROG} --seeds {','.join(map(str, seeds))} {' '.join(train_args)}`".rstrip(), ""]
    if rows:
        md.append(markdown(rows))
        if len(complete) < MIN_SEEDS:
            md += ["", f"(fewer than {MIN_SEEDS} complete seeds: no confidence intervals)"]
    if failed:
        md += ["", "Not complete: " + ", ".join(
            f"seed {s} (exit {runs[s].get('returncode')}, log {runs[s]['log']})" for s in failed)]
    write_text_atomic(out / "seeds.md", "\n".join(md) + "\n")
    return data


def _parser() -> argparse.ArgumentParser:
    from agents.cli import _Parser

    p = _Parser(prog=PROG, description=__doc__.splitlines()[0].replace("``", ""),
                epilog="Every other option goes to train.py (python train.py --help).",
                allow_abbrev=False)
    p.add_argument("--seeds", required=True, help="training seeds, e.g. 0,1,2")
    p.add_argument("--out", type=Path, required=True, help="folder of the seed runs")
    p.add_argument("--workers", type=int, default=1, help="seeds trained at once (default 1)")
    p.add_argument("--backend", default="process",
                   help="where the seeds run: process (default) or ray")
    p.add_argument("--ray-address", default=None,
                   help="HOST:PORT of a running Ray cluster for --backend ray (default: local)")
    return p


def main(argv: list[str] | None = None) -> int:
    from agents.cli import build_config, parser
    from excav_gym.parallel import check_backend

    a, rest = _parser().parse_known_args(argv)
    try:
        seeds = parse_seeds(a.seeds)
        if a.workers < 1:
            raise ValueError(f"--workers {a.workers} is invalid: it must be >= 1")
        own = [o for o in rest if o.split("=")[0] in OWN]
        if own:
            raise ValueError(f"{own[0].split('=')[0]} is set per seed by {PROG}")
        check_backend(a.backend, a.ray_address)
        build_config(parser(prog=PROG).parse_args([*rest, "--seed", str(seeds[0])]))
    except ValueError as err:
        print(f"{PROG}: error: {str(err).splitlines()[0]}", file=sys.stderr)
        return 2
    data = run_seeds(seeds, a.out, rest, a.workers, a.backend, a.ray_address)
    print((a.out / "seeds.md").read_text().rstrip())
    print(f"\nwritten: {a.out / 'seeds.json'}, {a.out / 'seeds.md'}")
    return 0 if not data["failed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
