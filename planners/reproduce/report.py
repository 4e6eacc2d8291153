"""Writing the reproduction: ``table1``, ``table2``, ``sensitivity``, ``kbf_soil`` (JSON +
Markdown), the V-A figure and an index ``README.md``; the paper's numbers beside ours."""

from __future__ import annotations

import math
import os
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np

from excav_gym.fileio import write_text_atomic
from planners.compare.conditions import Condition, load_paper_tables, paper_values
from planners.reproduce import aggregate, kbf_stats
from planners.reproduce.common import jsonable
from planners.reproduce.config import ReproduceConfig
from planners.result import write_json_atomic

PAPER_FULL_WEIGHT_N = 1.6
"""The paper's full-bucket weight (N)."""


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def _group(task_list, results, group: str) -> list[dict[str, Any]]:
    return [results[t.key] for t in task_list if t.group == group and t.key in results]


def _wall(rows: list[dict[str, Any]]) -> float:
    return float(sum(r.get("wall_time_s", 0.0) for r in rows))


# ----------------------------------------------------------------------------- table I
def table1_markdown(data: dict[str, Any]) -> str:
    s = data["summary"]
    paper = load_paper_tables()
    lines = [
        "# Table I (fair): minimal joint-trajectory length, three-phase vs one-stage", "",
        f"K_bf band (K, K + {data['kbf_width']:g}) for both methods; one-stage best of "
        f"{data['starts']} starts; three-phase: grid widened until its optimum is inside every "
        "axis, then Nelder-Mead over (l_p, alpha_p, l_d, r) on the same dense check. "
        "`squared` = the paper's sum of squared differences of the 241 dense samples (rad^2); "
        "`arc` = sum of |dq| over the same samples (rad).", "",
        "| start (x, z) m | K_bf | paper 3-ph | paper 1-st | paper ratio | 3-ph grid | 3-ph refined "
        "| 1-stage | ratio squared | 3-ph arc | 1-st arc | ratio arc | l_p, alpha_p, l_d, r (refined) "
        "| grid on bound | rounds |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r, row in zip(data["conditions"], s["per_condition"], strict=True):
        c = Condition(**r["condition"])
        pv = paper_values(paper, 1, c)
        tp, one = r["methods"]["three-phase"], r["methods"]["one-stage"]
        p = tp.get("params") or {}
        par = (f"{p['l_p']:.3f}, {p['alpha_p_deg']:.1f} deg, {p['l_d']:.3f}, {p['r']:.3f}"
               if p else "-")
        lines.append(
            f"| ({c.x:g}, {c.z:g}) | {c.kbf:g} | {pv['three-phase']:.4f} | **{pv['one-stage']:.4f}** "
            f"| {pv['one-stage'] / pv['three-phase']:.2f} "
            f"| {_fmt((tp.get('grid_best') or {}).get('joint_length'), 4)} | {_fmt(tp.get('joint_length'), 4)} "
            f"| **{_fmt(one.get('joint_length'), 4)}** | {_fmt(row['joint_length_ratio'], 2)} "
            f"| {_fmt(tp.get('arc_length'), 2)} | {_fmt(one.get('arc_length'), 2)} "
            f"| {_fmt(row['arc_length_ratio'], 2)} | {par} | {_fmt(p.get('on_bound'))} "
            f"| {tp.get('grid_rounds', '-')} |")
    lines += [
        "", "## Summary (mean over conditions of one-stage / three-phase)", "",
        "| quantity | paper | ours |", "|---|---|---|",
        f"| squared length ratio (refined three-phase) | {_fmt(s['mean_paper_joint_length_ratio'])} "
        f"| {_fmt(s['mean_joint_length_ratio'])} |",
        f"| squared length ratio (widened grid, before refinement) | - | {_fmt(s['mean_grid_joint_length_ratio'])} |",
        f"| arc length ratio | - | {_fmt(s['mean_arc_length_ratio'])} |",
        f"| three-phase optima on a grid bound | - | {s['on_bound_count']} of {s['conditions']} |",
        f"| refined three-phase with no drag (l_d = 0) | - | {s['l_d_zero_count']} of {s['conditions']} |",
        f"| successes (three-phase, one-stage) | - | {s['success']['three-phase']}, {s['success']['one-stage']} of {s['conditions']} |",
        "",
        "`grid on bound`: the widened grid's best point sits on an end of an axis that could "
        "still be extended (no: inside every axis). l_d = 0 is a physical bound (no drag), not "
        "a grid artefact. The refined point is a local optimum of the continuous "
        "parameterisation from the best grid point.", "",
    ]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- table II
def _trip(m: dict[str, Any]) -> str:
    return " / ".join(_fmt(m.get(k), 2) for k in ("min", "mean", "std"))


def table2_block(title: str, conds: list[dict[str, Any]], summary: dict[str, Any],
                 width: float, starts: int) -> list[str]:
    paper = load_paper_tables()
    methods = [m for m in ("two-stage", "two-stage-length", "one-stage", "one-stage-warm")
               if m in summary["methods"]]
    lines = [f"## {title}", "",
             f"K_bf band (K, K + {width:g}) for every method; {starts} starts per method "
             "(seeds 0.., every initial interval 2 s, the same initial trajectory for every "
             "method); min / mean / std (ddof 0) over the successes; `ok` successes, `fb` "
             "fallbacks (valid plans that are not the method's own optimum; never successes).", "",
             "| start (x, z) m | K_bf | paper 2-stage | paper 1-stage | "
             + " | ".join(f"{m} min/mean/std (ok, fb)" for m in methods) + " |",
             "|---|---|---|---|" + "---|" * len(methods)]
    for r in conds:
        c = Condition(**r["condition"])
        pv = paper_values(paper, 2, c)
        cells = [f"{_trip(r['methods'][m])} ({r['methods'][m]['successes']}, "
                 f"{r['methods'][m]['fallbacks']})" for m in methods]
        lines.append(f"| ({c.x:g}, {c.z:g}) | {c.kbf:g} | {_trip(pv['two-stage'])} "
                     f"| {_trip(pv['one-stage'])} | " + " | ".join(cells) + " |")
    lines += ["", "| method | successes | fallbacks | mean duration (s) | mean std (s) "
              "| conditions with std ~ 0 | mean achieved K_bf | solve time (s, all starts) |",
              "|---|---|---|---|---|---|---|---|"]
    for m in methods:
        x = summary["methods"][m]
        lines.append(f"| {m} | {x['successes']}/{x['starts']} | {x['fallbacks']} "
                     f"| {_fmt(x['mean_duration'], 2)} | {_fmt(x['mean_std'], 2)} "
                     f"| {x['identical_std0']} | {_fmt(x['mean_kbf'], 2)} | {_fmt(x['solve_time_s'], 0)} |")
    pr = summary.get("paper_ratios", {})
    lines += ["", "| ratio (mean over conditions) | min | mean | std | conditions |",
              "|---|---|---|---|---|",
              f"| paper one-stage / two-stage | {_fmt(pr.get('min_ratio'))} | "
              f"{_fmt(pr.get('mean_ratio'))} | {_fmt(pr.get('std_ratio'))} | 12 |"]
    for k, v in summary["ratios"].items():
        lines.append(f"| {k} | {_fmt(v['min_ratio'])} | {_fmt(v['mean_ratio'])} "
                     f"| {_fmt(v['std_ratio'])} | {v['conditions_compared']} |")
    lines.append("")
    return lines


def table2_markdown(data: dict[str, Any]) -> str:
    lines = ["# Table II with ablations: total time (s)", ""]
    lines += table2_block(f"Band width {data['kbf_width']:g} (the comparison band)",
                          data["conditions"], data["summary"], data["kbf_width"], data["starts"])
    n = data.get("narrow")
    if n and n["conditions"]:
        lines += table2_block(f"Narrow band, width {n['kbf_width']:g}", n["conditions"],
                              n["summary"], n["kbf_width"], n["starts"])
    return "\n".join(lines)


# ----------------------------------------------------------------------------- sensitivity
def sensitivity_markdown(data: dict[str, Any]) -> str:
    lines = ["# Sensitivity of the mean ratios to the rule cone width", "",
             "Every rule cone (rules 2, 3, 6, 7; `RuleConfig` entry/exit translation and heading "
             "cones) set to the width; the default rules have 75 deg and a 60 deg exit-heading "
             f"cone. Conditions: {', '.join(data['conditions'])}; {data['starts']} start(s) per "
             "method. The paper gives no sensitivity.", "",
             "| cone (deg) | Table I squared ratio | Table I arc ratio | Table II mean ratio "
             "1-stage / 2-stage | 1-stage / 2-stage-length | successes (per method) |",
             "|---|---|---|---|---|---|"]
    for cone, v in data["cones"].items():
        t1, t2 = v.get("table1") or {}, v.get("table2") or {}
        r = t2.get("ratios", {})
        succ = ", ".join(f"{m} {x['successes']}/{x['starts']}" for m, x in t2.get("methods", {}).items())
        lines.append(f"| {cone} | {_fmt(t1.get('mean_joint_length_ratio'))} "
                     f"| {_fmt(t1.get('mean_arc_length_ratio'))} "
                     f"| {_fmt((r.get('one-stage/two-stage') or {}).get('mean_ratio'))} "
                     f"| {_fmt((r.get('one-stage/two-stage-length') or {}).get('mean_ratio'))} | {succ} |")
    lines.append("")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- V-A
def full_bucket(levels: dict[str, list[dict[str, Any]]], volume: float = 4.0e-4) -> dict[str, Any]:
    """The full-bucket weight against the paper's, and the soil model's holding limit."""
    from excav_gym.config import RobotConfig
    from excav_gym.soil import GRAVITY, SoilParams, SoilRandomization, capacity_fraction

    dens = [t["density"] for lv in levels.values() for v in lv for t in v["trials"]]
    rnd = SoilRandomization()
    b = RobotConfig().bucket
    ang = np.radians(np.arange(-180.0, 181.0, 1.0))
    cap = {f"{math.degrees(r):.0f}": float(capacity_fraction(b.plate_length, b.back_height, r, ang).max())
           for r in rnd.repose_angle + (SoilParams().repose_angle,)}
    cap_lift = {f"{math.degrees(r):.0f}": float(capacity_fraction(
        b.plate_length, b.back_height, r, np.radians([115.0]))[0])
        for r in rnd.repose_angle + (SoilParams().repose_angle,)}
    mean_d = float(np.mean(dens)) if dens else 0.5 * sum(rnd.density)
    return {
        "bucket_volume_m3": b.volume,
        "density_range_kg_m3": list(rnd.density),
        "mean_trial_density_kg_m3": mean_d,
        "full_weight_n_at_mean_density": b.volume * mean_d * GRAVITY,
        "full_weight_n_range": [b.volume * d * GRAVITY for d in rnd.density],
        "paper_full_weight_n": PAPER_FULL_WEIGHT_N,
        "density_matching_paper_kg_m3": PAPER_FULL_WEIGHT_N / (b.volume * GRAVITY),
        "max_capacity_fraction_by_repose_deg": cap,
        "capacity_fraction_at_lift_heading_115deg": cap_lift,
    }


def kbf_markdown(data: dict[str, Any]) -> str:
    fb = data["full_bucket"]
    lines = ["# K_bf vs excavated soil (the paper's Section V-A, in simulation)", "",
             f"{data['trials']} trials per K_bf level and condition (seeds {data['seed']}..); "
             "per trial the env (`ExcavGym/UR5Dig-v0`, fixed terrain) draws the soil "
             "parameters and the start; the one-stage planner plans the band "
             f"(K, K + {data['band_width']:g}) with the fixed finish time; the expert's tracker "
             "executes it in time (agents/kbf_soil.py); the weight is the held soil "
             "(`excavated_volume` x density x g) when the episode ends with the bucket out "
             "of the soil. `valid`: planned and out of the soil; statistics over valid "
             "trials.", "",
             "| condition | terrain | finish (s) | K_bf | valid | weight mean +- std (N) | fill "
             "| achieved K_bf | cut (cm^3) | spilled (cm^3) | pushed (cm^3) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for cond in data["conditions"]:
        for lv in cond["levels"]:
            v = [t for t in lv["trials"] if t["valid"]]

            def m(key, scale=1.0, v=v):
                x = [t[key] for t in v if t.get(key) is not None]
                return _fmt(float(np.mean(x)) * scale, 2) if x else "-"

            w = [t["weight_n"] for t in v]
            ws = f"{np.mean(w):.2f} +- {np.std(w):.2f}" if w else "-"
            lines.append(f"| {cond['name']} | {cond['terrain']} | {cond['finish_time']:g} | {lv['kbf']:g} "
                         f"| {len(v)}/{len(lv['trials'])} | {ws} | {m('fill')} | {m('kbf')} "
                         f"| {m('cut_volume', 1e6)} | {m('spilled_volume', 1e6)} | {m('pushed_volume', 1e6)} |")
    lines += ["", "## Findings", "", "| finding | reproduced | statistic |", "|---|---|---|"]
    for key, f in data["findings"].items():
        st = f["statistic"]
        if key == "a":
            txt = "; ".join(f"{n}: mean fill {_fmt(v['mean_fill'], 2)}, p {_fmt(v['p_less_than_full'], 4)}"
                            for n, v in st["per_condition"].items())
        elif key == "b":
            txt = "; ".join(f"{n}: rho {_fmt(v['rho'], 2)}, p {_fmt(v['p'], 4)}"
                            for n, v in st["per_condition"].items())
        else:
            txt = "; ".join(f"{n}: mean diff {_fmt(v['mean_difference_n'], 3)} N "
                            f"({_fmt(100 * v['relative_difference'] if v['relative_difference'] is not None else None, 1)} %), p {_fmt(v['p'], 4)} "
                            f"({v['n_pairs']} pairs)" for n, v in st["per_pair"].items())
        lines.append(f"| ({key}) {f['claim']} | {_fmt(f['reproduced'])} | {st['test']}: {txt} |")
    lines += ["", f"(c) and (d) also need the mean paired difference above "
              f"{100 * kbf_stats.MIN_RELATIVE_EFFECT:g} % of the lower condition's mean."]
    lines += ["", "## Full bucket", "",
              f"Bucket volume {fb['bucket_volume_m3'] * 1e6:.0f} cm^3; the env draws the density in "
              f"{fb['density_range_kg_m3'][0]:g}-{fb['density_range_kg_m3'][1]:g} kg/m^3, so a full "
              f"bucket weighs {fb['full_weight_n_range'][0]:.2f}-{fb['full_weight_n_range'][1]:.2f} N "
              f"({fb['full_weight_n_at_mean_density']:.2f} N at the trials' mean density "
              f"{fb['mean_trial_density_kg_m3']:.0f} kg/m^3), against the paper's ~{fb['paper_full_weight_n']:g} N; "
              f"{fb['density_matching_paper_kg_m3']:.0f} kg/m^3 (pine-needle soil is light) would match it. "
              "The soil model can never hold a full bucket: its capacity rule keeps only the part of the "
              "rectangular section below both rims' repose cones, at most "
              + ", ".join(f"{v:.2f} (repose {k} deg)" for k, v in fb["max_capacity_fraction_by_repose_deg"].items())
              + " of the volume at the best tilt (about 135 deg), and "
              + ", ".join(f"{v:.2f}" for v in fb["capacity_fraction_at_lift_heading_115deg"].values())
              + " at the expert's lift heading (115 deg).", ""]
    if data.get("discussion"):
        lines += ["## Discussion", "", data["discussion"], ""]
    return "\n".join(lines)


def kbf_figure(data: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from excav_gym.fileio import atomic_write

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    styles = {"flat-slow": ("tab:blue", "o"), "slope-slow": ("tab:orange", "s"),
              "flat-fast": ("tab:green", "^"), "slope-fast": ("tab:red", "D")}
    n = len(data["conditions"])
    for i, cond in enumerate(data["conditions"]):
        ks, mu, sd = [], [], []
        for lv in cond["levels"]:
            w = [t["weight_n"] for t in lv["trials"] if t["valid"]]
            if w:
                ks.append(lv["kbf"] + 0.04 * (i - (n - 1) / 2))
                mu.append(np.mean(w))
                sd.append(np.std(w))
        col, mk = styles.get(cond["name"], (None, "o"))
        ax.errorbar(ks, mu, yerr=sd, marker=mk, color=col, capsize=3, label=cond["name"])
    fb = data["full_bucket"]
    ax.axhline(fb["full_weight_n_at_mean_density"], color="k", ls="--",
               label=f"full bucket at mean density ({fb['full_weight_n_at_mean_density']:.2f} N)")
    ax.axhline(fb["paper_full_weight_n"], color="grey", ls=":", label="paper's full bucket (1.6 N)")
    ax.set_xlabel("requested K_bf (band lower end)")
    ax.set_ylabel("held soil weight out of the soil (N)")
    ax.set_title("Excavated soil vs K_bf (mean +- std over trials)")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_ylim(bottom=0.0)
    fig.tight_layout()
    atomic_write(path, lambda f: fig.savefig(f, dpi=120, format="png"))
    plt.close(fig)
    return path


DISCUSSION = """\
Mechanisms of the soil model (excav_gym/soil) behind each verdict:

* The held volume is `min(cut soil, capacity(heading))`, and the capacity depends on the
  bucket's tilt only (the rectangle's part below both rims' repose cones). During the drag the
  bucket is nearly flat (capacity ~0.3 of the volume) and fills to that; the curl raises the
  capacity, and what is still being cut in the curl fills it up to the capacity at the exit
  tilt. Every plan with K_bf >= 1 cuts more than that (cut volume 2.3-11.5x the bucket here), so the
  held soil is set by the exit tilt and the repose angle, not by K_bf: finding (b) saturates
  from the lowest level, and the spread comes from the soil draw (repose angle, density).
* Nothing depends on rate: capacity, spill and the push-ahead rule are quasi-static (no
  inertia of the soil, no flow time), so the 5 s / 10 s factor only acts through the
  slightly different planned paths; the paper's mechanism for (c) ("fewer soils escape")
  needs a time-dependent escape (soil flowing out over the rims at a finite rate, or a
  capacity that rises with the bucket's speed).
* The slope's extra fill in the paper (front soil confined by the soil above) needs a
  confinement that raises what enters the bucket; the model deposits displaced soil ahead
  of the bucket whatever the surface above it, so the terrain only acts through the path.
* (a) holds in the model, but for another reason than the paper's: not soil pushed away
  (pushed soil is excess over the capacity), but the capacity limit of a rectangular
  section with repose-angle free surfaces, which never reaches a full bucket.

Making (b)-(d) possible needs those mechanisms (a rate-dependent escape and a confinement
term), not parameter changes; no parameter was tuned to a finding."""


# ----------------------------------------------------------------------------- all
def write_all(cfg: ReproduceConfig, task_list, results, out: Path, wall: float,
              workers: int) -> dict[str, Any]:
    meta = {"command": "python -m planners " + " ".join(sys.argv[1:]),
            "config": cfg.to_dict(), "wall_time_s": wall, "workers": workers,
            "machine": {"platform": platform.platform(), "python": platform.python_version(),
                        "cpus": os.cpu_count()}}
    written: dict[str, Any] = {"wall_time_s": wall}
    parts = set(cfg.parts)
    index = ["# Reproduction of the paper's experiments (`python -m planners reproduce`)", "",
             f"Run: {'--quick' if cfg.quick else 'full'}; {workers} worker processes; wall time "
             f"{wall:.0f} s on {meta['machine']['cpus']} cores. Parts: {', '.join(cfg.parts)}.", ""]
    if "table1" in parts:
        conds = _group(task_list, results, "table1")
        data = {**meta, "kbf_width": cfg.kbf_width, "starts": cfg.t1_starts,
                "part_time_s": _wall(conds), "conditions": conds,
                "summary": aggregate.table1_summary(conds)}
        write_json_atomic(jsonable(data), out / "table1.json")
        write_text_atomic(out / "table1.md", table1_markdown(data))
        s = data["summary"]
        written["table1"] = s
        index += [f"* Table I (`table1.md`): mean ratio one-stage / three-phase squared "
                  f"{_fmt(s['mean_joint_length_ratio'])} (paper {_fmt(s['mean_paper_joint_length_ratio'])}), "
                  f"arc {_fmt(s['mean_arc_length_ratio'])}; three-phase on a grid bound in "
                  f"{s['on_bound_count']} of {s['conditions']}; task time {data['part_time_s']:.0f} s."]
    if parts & {"table2", "narrow"}:
        conds = _group(task_list, results, "table2")
        narrow = _group(task_list, results, "narrow")
        data = {**meta, "kbf_width": cfg.kbf_width, "starts": cfg.t2_starts,
                "part_time_s": _wall(conds), "conditions": conds,
                "summary": aggregate.table2_summary(conds) if conds else None,
                "narrow": {"kbf_width": cfg.narrow_width, "starts": cfg.narrow_starts or cfg.t2_starts,
                           "part_time_s": _wall(narrow), "conditions": narrow,
                           "summary": aggregate.table2_summary(narrow) if narrow else None}}
        write_json_atomic(jsonable(data), out / "table2.json")
        if conds:
            write_text_atomic(out / "table2.md", table2_markdown(data))
        written["table2"] = data["summary"]
        written["narrow"] = data["narrow"]["summary"]
        for label, s in (("Table II", data["summary"]), ("Table II narrow", data["narrow"]["summary"])):
            if s:
                r = s["ratios"]
                index.append(f"* {label} (`table2.md`): mean-duration ratio one-stage / two-stage "
                             f"{_fmt((r.get('one-stage/two-stage') or {}).get('mean_ratio'))}, one-stage / "
                             f"two-stage-length {_fmt((r.get('one-stage/two-stage-length') or {}).get('mean_ratio'))}; "
                             + ", ".join(f"{m} {x['successes']}/{x['starts']} ok + {x['fallbacks']} fb"
                                         for m, x in s["methods"].items()) + ".")
    if "sensitivity" in parts:
        cones = {}
        for cone in cfg.cones:
            c1 = _group(task_list, results, f"sens1_{cone:g}")
            c2 = _group(task_list, results, f"sens2_{cone:g}")
            cones[f"{cone:g}"] = {"table1": aggregate.table1_summary(c1) if c1 else None,
                                  "table2": aggregate.table2_summary(c2, paper_pairs=False) if c2 else None,
                                  "table1_conditions": c1, "table2_conditions": c2}
        data = {**meta, "conditions": list(cfg.sens_conditions), "starts": cfg.sens_starts,
                "cones": cones}
        write_json_atomic(jsonable(data), out / "sensitivity.json")
        write_text_atomic(out / "sensitivity.md", sensitivity_markdown(data))
        written["sensitivity"] = {k: {"table1": (v["table1"] or {}).get("mean_joint_length_ratio"),
                                      "table1_arc": (v["table1"] or {}).get("mean_arc_length_ratio"),
                                      "table2": ((v["table2"] or {}).get("ratios", {}).get("one-stage/two-stage") or {}).get("mean_ratio")}
                                  for k, v in cones.items()}
        index.append("* Sensitivity (`sensitivity.md`): " + "; ".join(
            f"{k} deg: T-I {_fmt(v['table1'])}, T-II {_fmt(v['table2'])}" for k, v in written["sensitivity"].items()))
    if "kbf" in parts:
        conds, levels = [], {}
        for name, terrain, ft in cfg.kbf_conditions:
            lv = sorted(_group(task_list, results, f"kbf_{name}"), key=lambda v: v["kbf"])
            levels[name] = lv
            conds.append({"name": name, "terrain": terrain, "finish_time": ft, "levels": lv})
        data = {**meta, "trials": cfg.kbf_trials, "seed": cfg.seed, "band_width": cfg.kbf_band_width,
                "slope_choice": SLOPE_CHOICE,
                "conditions": conds, "findings": kbf_stats.findings(levels),
                "full_bucket": full_bucket(levels), "discussion": DISCUSSION,
                "part_time_s": float(sum(v.get("wall_time_s", 0.0) for lv in levels.values() for v in lv))}
        write_json_atomic(jsonable(data), out / "kbf_soil.json")
        write_text_atomic(out / "kbf_soil.md", kbf_markdown(data))
        kbf_figure(data, out / "kbf_soil.png")
        written["kbf"] = {k: v["reproduced"] for k, v in data["findings"].items()}
        index.append("* K_bf vs soil (`kbf_soil.md`, `kbf_soil.png`): findings "
                     + ", ".join(f"({k}) {'reproduced' if v else 'not reproduced'}"
                                 for k, v in written["kbf"].items()) + ".")
    index.append("")
    write_text_atomic(out / "README.md", "\n".join(index))
    return written


SLOPE_CHOICE = (
    "slope:-0.03:-10: 10 deg rising towards the robot (the bucket drags up the slope), the "
    "same height as the flat terrain (flat:-0.03) at x = 0.6 m. The paper gives no angle; "
    "its explanation (front soil that is hard to push away because the soil above presses "
    "it) describes a bucket moving up a slope, and 10 deg lies in the env's own slope "
    "randomisation (+-12 deg).")
