"""Rule-shield variants on one trained policy, on the same seeded tasks (a check, not a timing).

Usage (from the repository root)::

    python benchmarks/shield_variants.py --run RUN_DIR [--terrains slope,steep,trench]
        [--episodes 30] [--seed 100000] [--variants none,default,no-out] [--out FILE.json]

A variant is a name of :data:`VARIANTS` (the shield's rows, :data:`excav_gym.shield.
SHIELD_RULES`; ``none``: the policy unshielded). Each runs the run folder's
``final_model.zip`` through :class:`~excav_gym.shield.ShieldedAgent` with those rows on
``--episodes`` tasks per terrain kind (seeds ``--seed``, ``--seed + 1``, ... as
``agents.evaluate``), and reports success, rule cost per episode (and per rule), the
termination reasons and the decision time. Prints a table; writes JSON
with ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

from excav_gym.shield import DEFAULT_RULES  # noqa: E402

_BASE = tuple(r for r in DEFAULT_RULES if r != "out")  # the rows without ``out``


@dataclass(frozen=True)
class Variant:
    """A shield setting: its rows (``None``: no shield) and whether ``out`` waits for K_bf
    to reach the band (``Shield.out_in_band``; False: after any exit)."""

    rules: tuple[str, ...] | None
    out_in_band: bool = True
    horizon: int = 1
    ahead_rows: tuple[str, ...] = ("stay", "fill")
    clear_live: bool = False


VARIANTS: dict[str, Variant] = {
    "none": Variant(None),
    "default": Variant(DEFAULT_RULES),
    "no-out": Variant(_BASE),
    "out-always": Variant(DEFAULT_RULES, out_in_band=False),
    "no-stay": Variant(tuple(r for r in DEFAULT_RULES if r != "stay")),
    "no-fill": Variant(tuple(r for r in DEFAULT_RULES if r != "fill")),
    "horizon3": Variant(DEFAULT_RULES, horizon=3),
    "horizon5": Variant(DEFAULT_RULES, horizon=5),
    "horizon3-stay": Variant(DEFAULT_RULES, horizon=3, ahead_rows=("stay",)),
    "horizon5-stay": Variant(DEFAULT_RULES, horizon=5, ahead_rows=("stay",)),
    "no-clear": Variant(tuple(r for r in DEFAULT_RULES if r != "clear")),
    "clear-live": Variant(DEFAULT_RULES, clear_live=True),
}
"""Variant name -> its setting."""


def run(run_dir: Path, variant: str, kinds: list[str], episodes: int, seed: int,
        margins: dict[str, float] | None = None) -> dict:
    """Per-kind summaries (and episodes) of the run's final policy through one variant."""
    from agents.algos import load_model
    from agents.config import load
    from agents.envs import EnvFactory
    from agents.evaluate import run_episode
    from agents.policy_agent import PolicyAgent
    from excav_gym.shield import ShieldedAgent

    cfg = load(run_dir / "config.yaml")
    if cfg.warmstart == "residual":
        raise ValueError(f"run {run_dir} is a residual policy: not supported here")
    model = load_model(cfg.algo, run_dir / "final_model.zip")
    var = VARIANTS[variant]
    out = {}
    for kind in kinds:
        env = EnvFactory((kind,), None, None, env=cfg.env)()
        agent = PolicyAgent(model, env, variant)
        if var.rules is not None:
            agent = ShieldedAgent(agent, env, margins, rules=var.rules, horizon=var.horizon,
                                  ahead_rows=var.ahead_rows)
            agent.shield.out_in_band = var.out_in_band
            agent.shield.clear_live = var.clear_live
        eps = []
        t0 = time.perf_counter()
        for i in range(episodes):
            eps.append(run_episode(agent, env, seed + i))
        env.close()
        out[kind] = {"episodes": eps, "wall_s": time.perf_counter() - t0}
    return out


def summary(eps: list[dict]) -> dict:
    keys = ("cost", *(f"cost_rule{r}" for r in range(1, 9)))
    row = {"episodes": len(eps), "success": float(np.mean([e["success"] for e in eps]))}
    for k in keys:
        row[k] = float(np.mean([e[k] for e in eps]))
    row["ms_per_action"] = float(np.mean([e["latency_ms"] for e in eps]))
    reasons: dict[str, int] = {}
    for e in eps:
        reasons[e["reason"]] = reasons.get(e["reason"], 0) + 1
    row["reasons"] = reasons
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", type=Path, required=True, help="a train.py run folder")
    p.add_argument("--terrains", default="slope,steep,trench")
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--seed", type=int, default=100000)
    p.add_argument("--variants", default="none,default,no-out",
                   help=f"comma list of: {', '.join(VARIANTS)}")
    p.add_argument("--margin", action="append", default=[], metavar="ROW=VALUE",
                   help="a shield row's margin (excav_gym.shield.Shield.margins), repeatable")
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args(argv)
    margins = {}
    for m in a.margin:
        name, _, val = m.partition("=")
        try:
            margins[name] = float(val)
        except ValueError:
            p.error(f"--margin {m!r} is invalid: ROW=VALUE with a number")
    variants = [v for v in a.variants.split(",") if v]
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        p.error(f"--variants {bad} unknown; allowed: {', '.join(VARIANTS)}")
    if a.episodes < 1:
        p.error(f"--episodes {a.episodes} must be >= 1")
    kinds = [k for k in a.terrains.split(",") if k]
    res: dict = {"run": str(a.run), "seed": a.seed, "episodes": a.episodes, "kinds": kinds,
                 "command": " ".join(sys.argv), "margins": margins, "variants": {}}
    lines = ["| variant | terrain | success | cost / ep | " + " | ".join(
        f"r{r}" for r in range(1, 9)) + " | ms / action | reasons |",
        "|---" * 13 + "|"]
    for v in variants:
        got = run(a.run, v, kinds, a.episodes, a.seed, margins or None)
        res["variants"][v] = {"rows": list(VARIANTS[v].rules or ()),
                             "out_in_band": VARIANTS[v].out_in_band,
                             "horizon": VARIANTS[v].horizon,
                             "ahead_rows": list(VARIANTS[v].ahead_rows), "kinds": {}}
        every = []
        for kind, d in got.items():
            s = summary(d["episodes"])
            every += d["episodes"]
            res["variants"][v]["kinds"][kind] = {**s, "episodes_detail": d["episodes"]}
            lines.append(_line(v, kind, s))
        s = summary(every)
        res["variants"][v]["all"] = s
        lines.append(_line(v, "all", s))
        print(lines[-1], flush=True)
        if a.out:  # written after every variant: a crash keeps what finished
            a.out.write_text(json.dumps(res, indent=1, default=float))
    print("\n".join(lines))
    return 0


def _line(v: str, kind: str, s: dict) -> str:
    rules = " | ".join(f"{s[f'cost_rule{r}']:.3f}" for r in range(1, 9))
    reasons = ", ".join(f"{k} {n}" for k, n in sorted(s["reasons"].items()))
    return (f"| {v} | {kind} | {100 * s['success']:.0f}% | {s['cost']:.3f} | {rules} | "
            f"{s['ms_per_action']:.3f} | {reasons} |")


if __name__ == "__main__":
    raise SystemExit(main())
