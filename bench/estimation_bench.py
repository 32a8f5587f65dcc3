"""Articulation estimation benchmark (issue 18): the kitchen's 23 joints (per articulated
sub-tree) at σ = 0 / 5 mm + 2° / 10 mm + 5° / 20 mm + 10° and with 10 % outliers at
10 mm + 5°, Kineverse's families beside the Sturm-style baseline (fixed, prismatic,
revolute) on the same observations; the gallery's mechanisms at 10 mm + 5° with 10 %
outliers; and the time to fit one 1-DoF edge (a hinge) from 200 observations, every
family, median of 5 (``fit_ms_per_edge`` wall time, ``fit_cpu_ms_per_edge`` this process'
CPU time: on a loaded machine the wall time mostly waits; the baseline's beside them).

``family_accuracy`` and ``structure_accuracy`` are shares (1.0 = 23/23); ``axis_error_deg``
is over the joints whose family is right. ``mechanisms.<name>.family`` is the family found
for the mechanism's featured pair (the nut: screw; the piston relative to the crank: a
1-DoF path, path or planar; the ball: spherical; the coupler relative to the ground: path
or planar), ``pairs`` every scored pair's [truth, ours, baseline], ``structure`` and
``loops`` [right, of] (tree edges that are joints; joints closing a loop with the right
family); ``featured_right`` and ``joints_right`` count over ``draws`` noise draws.

Run: ``python bench/estimation_bench.py [--json] [--steps 20] [--seed 0]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from typing import Any

import numpy as np

from kineverse.demos._estimation_eval import BASELINE, FULL, Level, observe
from kineverse.demos._estimation_mechanisms import FEATURED, hinge
from kineverse.demos._estimation_report import aggregate
from kineverse.demos.estimation import DEFAULT_LEVELS, evaluate, levels_with_outliers
from kineverse.estimation import estimate_articulation

TARGET = Level(10.0, 5.0, 0.1)


def _level(row: dict[str, Any]) -> dict[str, Any]:
    right, total = row["family"]
    edges_right, edges = row["structure"]
    axis = row["axis_deg"] or {"p50": None, "max": None}
    return {
        "sigma_mm": row["mm"],
        "sigma_deg": row["deg"],
        "outliers": row["outliers"],
        "family_accuracy": right / total,
        "axis_error_deg": {"p50": axis["p50"], "max": axis["max"]},
        "structure_accuracy": edges_right / edges,
    }


def _mechanisms(draws: list[list[dict[str, Any]]]) -> dict[str, Any]:
    """Per mechanism, from the first draw: the featured pair's family (ours, the
    baseline's), every scored pair's, structure and loops; over all draws: how often the
    featured pair and every pair came out right."""
    out: dict[str, Any] = {}
    for k, runs in enumerate(draws):
        by_method = {r["method"]: r["scenes"] for r in runs}
        for ours, base in zip(by_method["kineverse"], by_method["baseline"], strict=True):
            name, pair = ours["scene"], FEATURED[ours["scene"]]
            mine = next(j for j in ours["joints"] if j["pair"] == pair)
            theirs = next(j for j in base["joints"] if j["pair"] == pair)
            if k == 0:
                out[name] = {
                    "pair": pair,
                    "truth": mine["truth"],
                    "family": mine["family"],
                    "pitch_error": mine.get("pitch_error"),
                    "centre_error_m": mine.get("centre_m"),
                    "baseline": theirs["family"],
                    "pairs": {j["pair"]: [j["truth"], j["family"], b["family"]]
                              for j, b in zip(ours["joints"], base["joints"], strict=True)},
                    "structure": ours["structure"], "baseline_structure": base["structure"],
                    "loops": ours["loops"], "baseline_loops": base["loops"],
                    "draws": len(draws), "featured_right": 0, "baseline_featured_right": 0,
                    "joints_right": 0.0, "baseline_joints_right": 0.0,
                }  # fmt: skip
            row = out[name]
            row["featured_right"] += int(mine["correct"])
            row["baseline_featured_right"] += int(theirs["correct"])
            row["joints_right"] += _share(ours["joints"]) / len(draws)
            row["baseline_joints_right"] += _share(base["joints"]) / len(draws)
    return out


def _share(joints: list[dict[str, Any]]) -> float:
    return sum(j["correct"] for j in joints) / len(joints)


def _fit_ms(families: tuple[str, ...], repeat: int = 5) -> tuple[float, float]:
    """Median wall and CPU (this process) time [ms] of one edge's estimate."""
    obs, _ = observe(hinge(200), TARGET, np.random.default_rng(7))
    wall, cpu = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        estimate_articulation(obs, families, root="frame", noise=TARGET.noise)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall) * 1e3, statistics.median(cpu) * 1e3


def run(steps: int, seed: int, progress: bool, scope: str, draws: int = 5) -> dict[str, Any]:
    levels = levels_with_outliers(DEFAULT_LEVELS, 0.1)
    kitchen = evaluate(levels, ["kitchen"], steps, seed, progress, scope)
    rows = aggregate(kitchen)
    mech = [evaluate([TARGET], ["mechanisms"], steps, seed + k, False) for k in range(draws)]
    (wall, cpu), (base_wall, base_cpu) = _fit_ms(FULL), _fit_ms(BASELINE)
    return {
        "kitchen": {
            "levels": [_level(r) for r in rows if r["method"] == "kineverse"],
            "baseline": [_level(r) for r in rows if r["method"] == "baseline"],
            "scope": scope,
        },
        "mechanisms": _mechanisms(mech),
        "fit_ms_per_edge": wall,
        "fit_cpu_ms_per_edge": cpu,
        "baseline_fit_ms_per_edge": base_wall,
        "baseline_fit_cpu_ms_per_edge": base_cpu,
        "kitchen_seconds": {
            m: sum(r["seconds"] for r in rows if r["method"] == m)
            for m in ("kineverse", "baseline")
        },
        "load_average": list(os.getloadavg()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--steps", type=int, default=20, help="observations per joint motion")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--draws", type=int, default=5, help="noise draws of the mechanisms (seeds from --seed)"
    )
    parser.add_argument(
        "--kitchen", choices=("subtrees", "whole"), default="subtrees",
        help="the kitchen per articulated sub-tree or as one scene of 24 parts",
    )  # fmt: skip
    args = parser.parse_args()
    result = run(args.steps, args.seed, not args.json, args.kitchen, args.draws)
    print(json.dumps(result) if args.json else json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
