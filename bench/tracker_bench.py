"""Configuration tracker benchmark: the thesis method and the default method on the
kitchen's 23 DoF / 60 poses under the thesis' protocol (Table 4.2), in the same run on the
same observations (sample by sample in turn).

``iteration_us`` is the median over samples of one update's wall time divided by its
iterations (the thesis' "iteration duration": everything an update does), ``update_us``
the median update; ``per_level`` are the statistics of each noise level, ``cumulative``
those over levels 0…k (how the original script aggregated, comparable with Table 4.2).

Run: ``python bench/tracker_bench.py [--json] [--samples 200] [--seed 0]``
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np

from kineverse import assets
from kineverse.demos._tracker_protocol import (
    KITCHEN_GROUPS,
    configurations,
    run_configuration,
    stats,
)
from kineverse.demos.tracker import THESIS_TABLE_4_2
from kineverse.kinematics import ForwardKinematics, load_urdf
from kineverse.model import Model

METHODS = ("thesis", "default")
KEYS = ("sigma_lin", "mean_error", "sd_error", "max_error", "mean_iterations")


def run(samples: int, seed: int, progress: bool) -> dict:
    model = Model()
    root = load_urdf(model, assets.urdf("iai_kitchen"))
    frames = configurations(model, root, KITCHEN_GROUPS)[-1]  # 23 DoF, 60 poses
    fk = ForwardKinematics(model, root)
    levels = list(zip(np.linspace(0, 0.15, 5), np.linspace(0, 0.17453, 5), strict=True))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=5 * samples, desc="tracker bench", unit="sample")
    runs = run_configuration(
        model,
        frames,
        fk,
        levels,
        samples=samples,
        rng=np.random.default_rng(seed),
        starts={m: {} for m in METHODS},
        quarter=False,
        progress=bar.update if bar is not None else (lambda n: None),
    )
    if bar is not None:
        bar.close()
    out: dict = {"iteration_us": {}, "update_us": {}, "per_level": {}, "cumulative": {}}
    for m, (levels_m, tracker) in runs.items():
        out["iteration_us"][m] = statistics.median(
            t * 1e6 for lv in levels_m for t in lv.iteration_s
        )
        out["update_us"][m] = statistics.median(t * 1e6 for lv in levels_m for t in lv.update_s)
        for kind in ("per_level", "cumulative"):
            rows = stats(levels_m, cumulative=kind == "cumulative")
            out[kind][m] = [{k: r[k] for k in KEYS} for r in rows]
        out["dof"], out["poses"] = len(tracker.symbols), len(frames)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--samples", type=int, default=200, help="samples per noise level")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    result = run(args.samples, args.seed, progress=not args.json)
    if args.json:
        print(json.dumps(result))
        return
    print(json.dumps(result, indent=1))
    print("thesis (Table 4.2, cumulative): mean, sd, max error, iterations, iteration ms")
    for row in THESIS_TABLE_4_2:
        print("  ", row)


if __name__ == "__main__":
    main()
