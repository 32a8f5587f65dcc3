"""The estimation evaluation's statistics, its table (``estimation.md``) and its plots."""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ._estimation_truth import BASELINE_KINDS

__all__ = ["aggregate", "plot", "write_table"]

_COLORS = (("kineverse", "tab:blue"), ("baseline", "tab:orange"))
_METRICS = ("axis_deg", "axis_m", "pitch_error", "value_rms_m", "value_rms_deg", "centre_m")


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    return {"p50": float(np.median(values)), "max": float(np.max(values))}


def aggregate(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (level, method, group): joints whose family is right (``family``), right or
    reported not identifiable (``honest``), right among the joints of the baseline's kinds
    (``baseline_kinds``: fixed, prismatic, revolute), the metrics' median and maximum over
    the right ones, structure (tree edges right), loop-closing joints right (``loops``),
    pairs and seconds."""
    out = []
    for run in runs:
        groups: dict[str, list[dict[str, Any]]] = {}
        for scene in run["scenes"]:
            groups.setdefault(scene["group"], []).append(scene)
        for group, rows in groups.items():
            joints = [j for s in rows for j in s["joints"]]
            right = sum(j["correct"] for j in joints)
            kinds = [j for j in joints if j["truth"] in BASELINE_KINDS]
            entry: dict[str, Any] = {
                "label": run["label"], **run["level"], "method": run["method"], "group": group,
                "family": [right, len(joints)],
                "honest": [sum(j["honest"] for j in joints), len(joints)],
                "baseline_kinds": [sum(j["correct"] for j in kinds), len(kinds)],
                "structure": [sum(s["structure"][0] for s in rows),
                              sum(s["structure"][1] for s in rows)],
                "loops": [sum(s["loops"][0] for s in rows), sum(s["loops"][1] for s in rows)],
                "pairs": sum(s["pairs"] for s in rows),
                "seconds": sum(s["seconds"] for s in rows),
            }  # fmt: skip
            for m in _METRICS:
                entry[m] = _stats([j[m] for j in joints if m in j])
            out.append(entry)
    return out


def _fmt(stats: dict[str, float] | None, scale: float = 1.0, digits: int = 2) -> str:
    if stats is None:
        return "–"
    return f"{stats['p50'] * scale:.{digits}f} / {stats['max'] * scale:.{digits}f}"


def _frac(pair: list[int]) -> str:
    return f"{pair[0]}/{pair[1]}"


def write_table(path: FilePath, summary: dict[str, Any]) -> FilePath:
    """``estimation.md``: one table per scene group, the mechanisms' joints one by one,
    and every wrong family at the outlier level."""
    lines = [
        "# Articulation estimation on ground truth",
        "",
        f"Each joint opened and closed once ({summary['steps']} observations per motion), "
        "observed with the tracker's noise model (a translation of N(0, σ) length along a "
        "random direction and a rotation by N(0, σ) about a random axis, in the part's "
        "frame; the estimator is told σ/√3 per axis); outliers are poses replaced by random "
        "ones. *kineverse*: "
        f"{', '.join(summary['families']['kineverse'])}; *baseline* (Sturm et al.): "
        f"{', '.join(summary['families']['baseline'])}; same observations, same fitting. "
        "*family*: the joint's own family; a 1-DoF path across a closed chain needs the "
        "path family (or planar, the motion being planar). *honest*: right or reported not "
        "identifiable (no wrong joint). *baseline's kinds*: family right among the joints "
        "the baseline's families can explain. *structure*: tree edges that are joints of "
        "the scene (in a closed chain any spanning tree of its joints); *loops*: joints "
        "left out of the tree (closing a loop) whose pair has the right family. Metrics "
        "over the joints whose family is right, as median / max. "
        + (
            "The kitchen is one scene: its root link and the 23 parts its joints move."
            if summary.get("kitchen") == "whole"
            else "The kitchen is evaluated per articulated sub-tree (8 bodies with the "
            "parts their joints move: 60 of its 276 pairs)."
        ),
        "",
    ]
    rows = summary["aggregate"]
    for group in summary["groups"]:
        lines += [
            f"## {group}",
            "",
            "| noise | method | family | honest | baseline's kinds | axis error [°] | "
            "axis position [mm] | pitch error [mm/rad] | joint RMS prismatic [mm] | "
            "joint RMS revolute [°] | structure | loops | pairs | time [s] |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in (r for r in rows if r["group"] == group):
            lines.append(
                f"| {r['label']} | {r['method']} | {_frac(r['family'])} | "
                f"{_frac(r['honest'])} | {_frac(r['baseline_kinds'])} | "
                f"{_fmt(r['axis_deg'])} | {_fmt(r['axis_m'], 1e3, 1)} | "
                f"{_fmt(r['pitch_error'], 1e3)} | {_fmt(r['value_rms_m'], 1e3, 1)} | "
                f"{_fmt(r['value_rms_deg'])} | {_frac(r['structure'])} | "
                f"{_frac(r['loops'])} | {r['pairs']} | {r['seconds']:.1f} |"
            )
        lines.append("")
    last = [run for run in summary["runs"] if run["label"] == summary["runs"][-1]["label"]]
    lines += [f"## Joint by joint at {last[0]['label']}", ""]
    lines += ["| scene | pair | truth | kineverse | baseline |", "|---|---|---|---|---|"]
    by_method = {run["method"]: run for run in last}
    ours, base = by_method["kineverse"]["scenes"], by_method["baseline"]["scenes"]
    for s_ours, s_base in zip(ours, base, strict=True):
        for j, b in zip(s_ours["joints"], s_base["joints"], strict=True):
            if s_ours["group"] == "kitchen" and j["correct"] and b["correct"]:
                continue  # the kitchen's right ones are in the table above
            mark = {True: "✓", False: "✗"}
            lines.append(
                f"| {s_ours['scene']} | {j['pair']} | {j['truth']} | "
                f"{j['family']} {mark[j['correct']]} | {b['family']} {mark[b['correct']]} |"
            )
    lines.append("")
    path.write_text("\n".join(lines))
    return path


def plot(outdir: FilePath, summary: dict[str, Any]) -> list[FilePath]:
    """``estimation_levels.png``: per group family accuracy and axis error over the
    levels, both methods; returns the written files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, groups = summary["aggregate"], summary["groups"]
    labels = [r["label"] for r in rows if r["group"] == groups[0] and r["method"] == "kineverse"]
    fig, axes = plt.subplots(2, len(groups), figsize=(max(4.6 * len(groups), 7), 7), squeeze=False)
    x = np.arange(len(labels))
    for col, group in enumerate(groups):
        for k, (method, color) in enumerate(_COLORS):
            sel = [r for r in rows if r["group"] == group and r["method"] == method]
            acc = [r["family"][0] / max(r["family"][1], 1) for r in sel]
            bars = axes[0, col].bar(x + (k - 0.5) * 0.38, acc, 0.38, color=color, label=method)
            axes[0, col].bar_label(bars, fmt="%.2f", fontsize=6)
            p50 = [np.nan if r["axis_deg"] is None else r["axis_deg"]["p50"] for r in sel]
            top = [np.nan if r["axis_deg"] is None else r["axis_deg"]["max"] for r in sel]
            axes[1, col].plot(x, p50, "o-", color=color, label=f"{method} median")
            axes[1, col].plot(x, top, "v--", color=color, alpha=0.6, label=f"{method} max")
        axes[0, col].set_title(f"{group}: family accuracy")
        axes[0, col].set_ylim(0, 1.12)
        axes[1, col].set_title(f"{group}: axis angle error [°]")
        axes[1, col].set_ylim(bottom=0)
        for ax in axes[:, col]:
            ax.set_xticks(x, [lb.replace(" + ", "\n+ ") for lb in labels], fontsize=7)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="lower left")
    axes[1, 0].legend(fontsize=7)
    fig.suptitle("Estimation: Kineverse's families vs the Sturm-style baseline")
    fig.tight_layout()
    path = outdir / "estimation_levels.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path, _plot_scenes(plt, outdir, summary)]


def _plot_scenes(plt: Any, outdir: FilePath, summary: dict[str, Any]) -> FilePath:
    """``estimation_scenes.png``: per scene at the last level, the share of joints whose
    family is right and of tree edges right, both methods."""
    label = summary["runs"][-1]["label"]
    runs = {r["method"]: r["scenes"] for r in summary["runs"] if r["label"] == label}
    names = [s["scene"] for s in runs["kineverse"]]
    x = np.arange(len(names))
    fig, axes = plt.subplots(2, 1, figsize=(max(7, 0.75 * len(names) + 2), 6), sharex=True)
    for k, (method, color) in enumerate(_COLORS):
        rows = runs[method]
        family = [np.mean([j["correct"] for j in s["joints"]]) for s in rows]
        structure = [s["structure"][0] / max(s["structure"][1], 1) for s in rows]
        for ax, values in ((axes[0], family), (axes[1], structure)):
            bars = ax.bar(x + (k - 0.5) * 0.38, values, 0.38, color=color, label=method)
            ax.bar_label(bars, fmt="%.2f", fontsize=6)
    axes[0].set_title(f"joints with the right family ({label})")
    axes[1].set_title("tree edges right (structure)")
    for ax in axes:
        ax.set_ylim(0, 1.12)
        ax.grid(alpha=0.3, axis="y")
    axes[1].set_xticks(x, [n.replace("_", " ") for n in names], rotation=35, ha="right", fontsize=8)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    path = outdir / "estimation_scenes.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
