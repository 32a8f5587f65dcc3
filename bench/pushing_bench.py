"""Pushing benchmark (thesis Table 4.4): PR2, Fetch on an omni base and Fetch on its
differential drive close the 12 kitchen parts; per variant the parts closed, the mean
iterations, the mean and σ of the iteration time (σ over the parts' mean times, as the
thesis computed it) and the geometry's share. An iteration is everything one cycle does:
the contact link's and the part's poses into coal, the closest-point query, the QP's
matrices, the solve and the integration; logging is outside the timing.

Peers in the same run: a fixed numpy workload timed the same way (the machine's noise),
the thesis' figures (Table 4.4, 2020 hardware) and the thesis'
formulation run here (``--variant thesis`` of the demo: no keep-contact row), with the
end effector's oscillations (sign changes of its normal velocity in contact) of both.

Run: ``python bench/pushing_bench.py [--json] [--robots pr2 fetch-omni] [--parts N]``
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from kineverse.demos import pushing
from kineverse.demos._pushing_world import PARTS, ROBOTS, build


def variant(world, parts, name: str) -> dict:
    runs = [pushing.push(world, p, variant=name) for p in parts]
    per_part = np.array([np.mean(r.seconds) * 1e3 for r in runs])
    return {
        "parts": len(runs),
        "closed": sum(r.closed for r in runs),
        "iterations_mean": round(float(np.mean([r.iterations for r in runs])), 2),
        "iteration_ms_mean": round(float(per_part.mean()), 4),
        "iteration_ms_sd": round(float(per_part.std()), 4),
        "geometry_ms_mean": round(
            float(np.mean([np.mean(r.geometry_seconds) * 1e3 for r in runs])), 4
        ),
        "iteration_ms_median": round(
            float(np.median(np.concatenate([r.seconds for r in runs])) * 1e3), 4
        ),
        "geometry_ms_median": round(
            float(np.median(np.concatenate([r.geometry_seconds for r in runs])) * 1e3), 4
        ),
        "oscillations": sum(r.oscillations for r in runs),
        "not_closed": [r.part for r in runs if not r.closed],
    }


def fixed_workload(calls: int = 2000) -> dict:
    """The machine's own noise: a fixed ~0.25 ms numpy workload timed like an iteration
    (on a loaded 2-core machine preemption adds the same spikes to both means)."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((60, 60)) + 60 * np.eye(60)
    b = rng.standard_normal(60)
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        for _ in range(12):
            np.linalg.solve(a, b)
        times.append(time.perf_counter() - start)
    t = np.array(times) * 1e3
    return {"ms_mean": round(float(t.mean()), 4), "ms_median": round(float(np.median(t)), 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print JSON only")
    parser.add_argument("--robots", nargs="+", choices=ROBOTS, default=list(ROBOTS))
    parser.add_argument("--parts", type=int, default=len(PARTS), help="the first N parts")
    args = parser.parse_args()
    parts = PARTS[: args.parts]
    out: dict = {"variants": {}, "thesis_formulation": {}, "thesis_table_4_4": {}}
    start = time.perf_counter()
    for robot in args.robots:
        world = build(robot)
        out["variants"][robot] = variant(world, parts, "kineverse")
        out["thesis_formulation"][robot] = variant(world, parts, "thesis")
        mean, sd, dofs = pushing.THESIS[robot]
        out["thesis_table_4_4"][robot] = {
            "iteration_ms_mean": mean,
            "iteration_ms_sd": sd,
            "dofs": dofs,
        }
        if not args.json:
            print(robot, json.dumps(out["variants"][robot]), flush=True)
    out["fixed_workload"] = fixed_workload()
    out["load_average"] = round(os.getloadavg()[0], 1)
    out["wall_s"] = round(time.perf_counter() - start, 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
