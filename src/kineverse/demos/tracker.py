"""The configuration tracker's evaluation (thesis §4.2.2, Table 4.2, Fig. 4.20).

The protocol of the original script (experiments.md §5): the kitchen's 60 links in 26
cumulative groups give 22 (DoF, poses) configurations; per configuration 5 noise levels
σ_lin = linspace(0, 0.15) m, σ_ang = linspace(0, 0.17453) rad, ``samples`` each; ground
truth uniform within the joint limits; each observed pose gets a translation along a random
unit direction with a N(0, σ_lin) length and a rotation about a random unit axis by a
N(0, σ_ang) angle, in the link's own frame; at most 10 iterations; each sample
warm-starts from the previous estimate. The error of a sample is the mean over joints of
|q* − q̂| (metres and radians mixed, as the thesis did). Statistics are given per noise
level and cumulative over levels 0…k (how the original aggregated). ``urdf=``: the same
protocol on any URDF, every link observed, all DoF in one group.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import assets
from ..kinematics import ForwardKinematics, load_urdf
from ..model import Model
from ._tracker_protocol import KITCHEN_GROUPS, configurations, run_configuration, stats

__all__ = ["THESIS_TABLE_4_2", "main"]

#: Table 4.2 (23 DoF, 60 poses): mean, σ and max error, mean iterations, iteration [ms]
THESIS_TABLE_4_2 = (
    (0.0, 0.0, 2e-5, 2e-5, 1e-4, 3.65, 13.0),
    (0.038, 0.044, 0.015, 0.016, 0.059, 6.82, 14.8),
    (0.075, 0.087, 0.030, 0.026, 0.107, 7.88, 15.3),
    (0.113, 0.130, 0.044, 0.034, 0.154, 8.41, 15.6),
    (0.150, 0.175, 0.057, 0.041, 0.190, 8.73, 15.7),
)


def main(
    *,
    samples: int = 200,
    max_iterations: int = 10,
    noise_steps: int = 5,
    seed: int = 0,
    method: str = "default",
    out: str | FilePath = "tracker",
    thesis_compat: bool = False,
    urdf: str | FilePath | None = None,
    packages: Mapping[str, str] | None = None,
    progress: bool = True,
    backend: str = "c",
    record: bool = False,
) -> dict[str, Any]:
    """Run the protocol, write the CSV, ``table_4_2.md`` and ``fig_4_20.png`` into ``out``
    and return the summary (per configuration and for the largest one). ``record``: the
    largest configuration's samples as ``tracker.mcap``, ground truth and estimate side
    by side (``kineverse view --replay``)."""
    model = Model()
    root = load_urdf(model, urdf or assets.urdf("iai_kitchen"), packages=packages)
    configs = configurations(model, root, None if urdf else KITCHEN_GROUPS)
    fk = ForwardKinematics(model, root, backend=backend)  # type: ignore[arg-type]
    levels = list(
        zip(np.linspace(0, 0.15, noise_steps), np.linspace(0, 0.17453, noise_steps), strict=True)
    )
    rng = np.random.default_rng(seed)
    bar = _progress(len(configs) * len(levels) * samples, progress, method)
    results = []
    start: dict[Any, float] = {}
    recorded: list[tuple[tuple, np.ndarray, np.ndarray]] = []
    try:
        for frames in configs:
            runs = run_configuration(
                model, frames, fk, levels, samples=samples, rng=rng, starts={method: start},
                quarter=thesis_compat, progress=bar.update, max_iterations=max_iterations,
                backend=backend,
                on_sample=(lambda *a: recorded.append(a))
                if record and frames is configs[-1] else None,
            )  # fmt: skip
            per, tracker = runs[method]
            start = tracker.estimate
            results.append((len(tracker.symbols), len(frames), per))
    finally:
        bar.close()
    outdir = FilePath(out)
    outdir.mkdir(parents=True, exist_ok=True)
    dof, poses, largest = results[-1]
    summary: dict[str, Any] = {
        "method": method,
        "model": str(urdf or "iai_kitchen"),
        "samples": samples,
        "thesis_compat": thesis_compat,
        "dof": dof,
        "poses": poses,
        "per_level": stats(largest, cumulative=False),
        "cumulative": stats(largest, cumulative=True),
        "csv": str(_write_csv(outdir / f"tracker_{method}.csv", results)),
    }
    if record:
        summary["recording"] = str(
            record_samples(outdir / "tracker.mcap", urdf or assets.urdf("iai_kitchen"),
                           str(root), recorded, packages)
        )  # fmt: skip
    summary["table"] = str(_write_table(outdir / "table_4_2.md", summary, urdf is None))
    summary["figure"] = str(_plot(outdir / "fig_4_20.png", results, summary, urdf is None))
    (outdir / f"summary_{method}.json").write_text(json.dumps(summary, indent=1))
    return summary


def record_samples(
    path: FilePath, source: Any, root: str, samples: list, packages: Any = None
) -> FilePath:
    """Samples (symbols, ground truth, estimate) as an MCAP recording of two copies of
    the model, ``truth`` and ``estimate`` beside it (shifted along y), one per 0.1 s."""
    import kineverse.math as km

    from ..interop.mcap import write_recording
    from ..model import Set

    model = Model()
    for prefix in ("truth", "estimate"):
        load_urdf(model, source, prefix=prefix, packages=packages)
    fk = ForwardKinematics(model, "truth", backend="casadi")
    ys = np.stack(list(fk.poses(fk.vector()).values()))[:, 1, 3]
    base = "estimate/links/" + model.get("estimate").root
    shift = km.translation(0, float(ys.max() - ys.min()) + 1, 0)
    model.insert_after(f"create {base}", "place estimate", Set(f"{base}/pose", shift))

    def renamed(prefix: str, s: Any) -> Any:
        return km.Position(prefix + s.dof[len(root) :])

    def frames() -> Any:
        for k, (symbols, truth, estimate) in enumerate(samples):
            values = {renamed("truth", s): v for s, v in zip(symbols, truth, strict=True)}
            values |= {renamed("estimate", s): v for s, v in zip(symbols, estimate, strict=True)}
            yield 0.1 * k, values

    write_recording(path, model, frames())
    return path


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool, method: str) -> Any:
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoBar()
    return tqdm(total=total, desc=f"tracker ({method})", unit="sample", smoothing=0.05)


_COLUMNS = (
    "DoF", "Poses", "Linear SD", "Angular SD", "Mean Error", "SD Error", "Min Error",
    "Max Error", "Mean Iterations", "Iteration Duration[s]", "Prismatic Error [m]",
    "Revolute Error [rad]", "Aggregation",
)  # fmt: skip


def _write_csv(path: FilePath, results: list) -> FilePath:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(_COLUMNS)
        for dof, poses, per in results:
            for kind in ("per level", "cumulative"):
                for row in stats(per, cumulative=kind == "cumulative"):
                    w.writerow(
                        [dof, poses]
                        + [f"{row[k]:.5f}" for k in ("sigma_lin", "sigma_ang", "mean_error",
                           "sd_error", "min_error", "max_error", "mean_iterations")]
                        + [f"{row['iteration_ms'] / 1e3:.7f}"]
                        + [f"{row[k]:.5f}" for k in ("prismatic_error", "revolute_error")]
                        + [kind]
                    )  # fmt: skip
    return path


def _fmt(v: float) -> str:
    return f"{v:.1e}" if 0 < abs(v) < 1e-3 else f"{v:.3f}"


def _write_table(path: FilePath, summary: dict[str, Any], kitchen: bool) -> FilePath:
    lines = [
        f"# Table 4.2 — tracker, {summary['dof']} DoF / {summary['poses']} poses, "
        f"method `{summary['method']}`, {summary['samples']} samples per level"
        + (", quarter-sphere noise (thesis-compat)" if summary["thesis_compat"] else ""),
        "",
        "| σ_lin [m] | σ_ang [rad] | rows | ∅ error | σ error | max error | ∅ iterations "
        "| iteration | prismatic [m] | revolute [rad] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, (per, cum) in enumerate(zip(summary["per_level"], summary["cumulative"], strict=True)):
        for name, row in (("per level", per), ("cumulative 0…k", cum)):
            lines.append(
                f"| {row['sigma_lin']:.3f} | {row['sigma_ang']:.3f} | {name} | "
                f"{_fmt(row['mean_error'])} | {_fmt(row['sd_error'])} | "
                f"{_fmt(row['max_error'])} | {row['mean_iterations']:.2f} | "
                f"{row['iteration_ms'] * 1e3:.0f} µs | {_fmt(row['prismatic_error'])} | "
                f"{_fmt(row['revolute_error'])} |"
            )
        if kitchen and k < len(THESIS_TABLE_4_2) and len(summary["per_level"]) == 5:
            t = THESIS_TABLE_4_2[k]
            lines.append(
                f"| {t[0]:.3f} | {t[1]:.3f} | thesis (cumulative) | {_fmt(t[2])} | "
                f"{_fmt(t[3])} | {_fmt(t[4])} | {t[5]:.2f} | {t[6]:.1f} ms | | |"
            )
    path.write_text("\n".join(lines) + "\n")
    return path


def _plot(path: FilePath, results: list, summary: dict[str, Any], kitchen: bool) -> FilePath:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    labels = [f"{r['sigma_lin']:.3f} m\n{r['sigma_ang']:.3f} rad" for r in summary["per_level"]]
    x = np.arange(len(labels))
    for ax, kind in ((axes[0, 0], "per_level"), (axes[0, 1], "cumulative")):
        for key, style in (("mean_error", "o-"), ("sd_error", "s-"), ("min_error", "v-"),
                           ("max_error", "^-")):  # fmt: skip
            ax.plot(x, [r[key] for r in summary[kind]], style, label=key.replace("_", " "))
        if kitchen and kind == "cumulative" and len(x) == 5:
            for i, key, color in ((2, "thesis mean", "C0"), (3, "thesis σ", "C1"),
                                  (4, "thesis max", "C3")):  # fmt: skip
                ax.plot(x, [t[i] for t in THESIS_TABLE_4_2], "x--", color=color, alpha=0.6,
                        label=key)  # fmt: skip
        ax.set_xticks(x, labels, fontsize=8)
        ax.set_ylabel("error (mean over joints of |q* − q̂|)")
        ax.set_title(f"{summary['dof']} DoF / {summary['poses']} poses — {kind.replace('_', ' ')}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    dofs = [d for d, _, _ in results]
    iters = [np.mean([lv.iterations for lv in per]) for _, _, per in results]
    # medians: on a shared machine the means follow the load (the tables keep the means)
    times = [np.median([t for lv in per for t in lv.iteration_s]) * 1e3 for _, _, per in results]
    axes[1, 0].plot(dofs, iters, "o-")
    axes[1, 0].set_xlabel("DoF")
    axes[1, 0].set_ylabel("mean iterations (all noise levels)")
    axes[1, 1].plot(dofs, times, "o-")
    axes[1, 1].set_xlabel("DoF")
    axes[1, 1].set_ylabel("median iteration duration [ms]")
    for ax in axes[1]:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"Fig. 4.20 — configuration tracker, method `{summary['method']}`")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
