"""The kitchen run's report: per opening the time to closed, false triggers, tracker error
against the simulator's ground truth, command rate and solve times; plot and animation."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ..sim import Opening
from ._kitchen_run import Recording

__all__ = ["animate", "base_series", "metrics", "plot", "save_series"]

CLOSED = 0.02  # the thesis' closed test: q < 0.02


def _truth(rec: Recording) -> tuple[np.ndarray, list[str], np.ndarray]:
    stamps = np.array([t for t, _ in rec.truth])
    names = list(rec.truth[0][1]) if rec.truth else []
    values = np.array([[row.get(n, np.nan) for n in names] for _, row in rec.truth])
    return stamps, names, values.reshape(len(stamps), len(names))


def _at(stamps: np.ndarray, t: float) -> int:
    """Index of the last truth row at or before ``t``."""
    return max(0, int(np.searchsorted(stamps, t, side="right")) - 1)


def metrics(rec: Recording, openings: Sequence[Opening]) -> dict[str, Any]:
    """The run's figures (keys of the benchmark's runs, plus per-opening details)."""
    stamps, names, truth = _truth(rec)
    column = {n: i for i, n in enumerate(names)}
    parts: list[dict[str, Any]] = []
    for o in openings:
        q = truth[:, column[o.part]] if o.part in column else np.zeros(len(stamps))
        after = np.flatnonzero((stamps >= o.t + o.ramp) & (q < CLOSED))
        closed_at = float(stamps[after[0]]) if len(after) else None
        parts.append({
            "part": o.part, "q": o.q, "opened_at": o.t,
            "closed": closed_at is not None,
            "time_to_close_s": None if closed_at is None else round(closed_at - o.t, 3),
        })  # fmt: skip
    triggers = [e for e in rec.events if e.get("event") == "trigger"]
    false = []
    for e in triggers:
        i = _at(stamps, float(e["stamp"])) if len(stamps) else 0
        j = column.get(e["dof"])
        if j is None or not len(stamps) or truth[i, j] < CLOSED:
            false.append(e)
    errors, worst = [], []
    for t, values, _sigma in rec.estimates:
        if not len(stamps):
            break
        row = truth[_at(stamps, t)]
        diff = [abs(v - row[column[n]]) for n, v in values.items() if n in column]
        if diff:
            errors.append((t, float(np.mean(diff)), float(np.max(diff))))
    solve = np.array([ms for _, ms in rec.commands]) if rec.commands else np.zeros(1)
    command_stamps = np.array([t for t, _ in rec.commands])
    span = float(command_stamps.max() - command_stamps.min()) if len(command_stamps) > 1 else 0
    closed_times = [float(p["time_to_close_s"]) for p in parts if p["closed"]]
    err = np.array([e[1] for e in errors]) if errors else np.zeros(1)
    worst = [e[2] for e in errors] or [0.0]
    return {
        "opened": len(parts),
        "closed": sum(p["closed"] for p in parts),
        "false_triggers": len(false),
        "time_to_close_s": {
            "mean": round(float(np.mean(closed_times)), 3) if closed_times else None,
            "max": round(float(np.max(closed_times)), 3) if closed_times else None,
        },
        "command_rate_hz": round((len(command_stamps) - 1) / span, 2) if span > 0 else 0.0,
        "solve_ms": {
            "p50": round(float(np.percentile(solve, 50)), 3),
            "p99": round(float(np.percentile(solve, 99)), 3),
        },
        "tracking_error": {"mean": round(float(err.mean()), 4), "max": round(max(worst), 4)},
        # MuJoCo resets an unstable simulation (time and every joint back to 0): the
        # figures after that are not of the scenario
        "sim_reset": bool(len(stamps) > 1 and np.any(np.diff(stamps) < 0)),
        "parts": parts,
        "tidy": {k: v for k, v in rec.tidy.items() if k not in ("v", "target")},
        # the simulator's clock: stalls of the host it slipped over (not caught up)
        "sim_clock": {k: rec.sim.get(k) for k in ("realtime_factor", "clock_slip_s", "slips")},
        # steps MuJoCo found unstable, restored by the simulator (sim_reset: reset instead)
        "sim_instabilities": rec.sim.get("instabilities", 0),
        "triggers": triggers,
        "false_trigger_events": false,
        "error_series": errors,
    }


def plot(
    rec: Recording, openings: Sequence[Opening], report: dict[str, Any], file: FilePath
) -> None:
    """Opened parts (truth and estimate) with the behaviour's events, tracker error and
    solve times over sim time, in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stamps, names, truth = _truth(rec)
    column = {n: i for i, n in enumerate(names)}
    fig, axes = plt.subplots(4, 1, figsize=(10, 12.5), sharex=True,
                             gridspec_kw={"height_ratios": [1.4, 1, 1, 1]})  # fmt: skip
    ax = axes[0]
    est_t = np.array([t for t, _, _ in rec.estimates])
    for k, part in enumerate(dict.fromkeys(o.part for o in openings)):
        color = f"C{k % 10}"
        short = part.rsplit("/", 1)[-1].replace("_joint", "")
        if part in column:
            ax.plot(stamps, truth[:, column[part]], color=color, label=f"{short} (truth)")
        est = [v.get(part, np.nan) for _, v, _ in rec.estimates]
        ax.plot(est_t, est, color=color, ls="--", lw=0.8, label="tracked")
    for e in rec.events:
        if e.get("event") in ("trigger", "closed", "gave up", "failed"):
            marker = {"trigger": "^", "closed": "o"}.get(e["event"], "x")
            ax.plot(e["stamp"], e["q"], marker, color="k", ms=6)
    ax.axhline(CLOSED, color="grey", lw=0.5)
    ax.set_ylabel("q [m or rad]")
    ax.set_title(
        f"opened {report['opened']}, closed {report['closed']}, false triggers "
        f"{report['false_triggers']} (▲ trigger, ● closed)"
    )
    ax.legend(fontsize=6, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.08))
    series = np.array(report["error_series"]) if report["error_series"] else np.zeros((0, 3))
    axes[1].plot(series[:, 0], series[:, 1], lw=0.8, label="mean over DoF")
    axes[1].plot(series[:, 0], series[:, 2], lw=0.5, alpha=0.6, label="max over DoF")
    axes[1].set_ylabel("|q̂ − q| [m or rad]")
    axes[1].set_yscale("symlog", linthresh=1e-3)
    axes[1].legend(fontsize=7)
    if rec.commands:
        c = np.array(rec.commands)
        axes[2].plot(c[:, 0], c[:, 1], ".", ms=1.5)
    axes[2].set_ylabel("solve [ms]")
    _plot_base(rec, axes[3])
    axes[3].set_xlabel("sim time [s]")
    axes[2].set_title(
        f"{report['command_rate_hz']} commands/s, solve p50 {report['solve_ms']['p50']} ms, "
        f"p99 {report['solve_ms']['p99']} ms", fontsize=9,
    )  # fmt: skip
    fig.tight_layout()
    fig.savefig(file, dpi=110)
    plt.close(fig)


def base_series(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Sim stamps and the robot base's (x, y, θ) from the recorded robot states."""
    rows = [(t, v) for t, v in rec.robot if any(n.endswith("/joints/base/x") for n in v)]
    if not rows:
        return np.zeros(0), np.zeros((0, 3))
    names = [next(n for n in rows[0][1] if n.endswith(f"/joints/base/{c}")) for c in
             ("x", "y", "theta")]  # fmt: skip
    return np.array([t for t, _ in rows]), np.array([[v[n] for n in names] for _, v in rows])


def save_series(rec: Recording, file: FilePath) -> None:
    """The run's time series as one ``.npz``: ``truth_t`` / ``truth`` (parts by
    ``truth_names``), ``base_t`` / ``base`` (x, y, θ), ``commands`` (stamp, solve ms)."""
    stamps, names, truth = _truth(rec)
    t, pose = base_series(rec)
    np.savez_compressed(
        file, truth_t=stamps, truth=truth, truth_names=np.array(names), base_t=t, base=pose,
        commands=np.array(rec.commands).reshape(-1, 2),
    )  # fmt: skip


def _plot_base(rec: Recording, ax: Any) -> None:
    t, pose = base_series(rec)
    for k, label in enumerate(("x [m]", "y [m]", "θ [rad]")):
        ax.plot(t, pose[:, k] if len(t) else [], lw=0.9, label=f"base {label}")
    ax.set_ylabel("base pose")
    ax.legend(fontsize=7, ncol=3)


def animate(frames: Sequence[FilePath], file: FilePath, *, fps: float = 8.0) -> FilePath | None:
    """An animated GIF of the rendered frames (None without frames)."""
    if not frames:
        return None
    from PIL import Image

    images = [Image.open(f).convert("P", palette=Image.Palette.ADAPTIVE) for f in frames]
    images[0].save(file, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return file
