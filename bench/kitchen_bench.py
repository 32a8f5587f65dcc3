"""The full kitchen system under noise (thesis §4.2.4): for each robot and noise factor α,
``kineverse demo kitchen`` with six scripted openings — server, simulator, tracker and
tidy-up behaviour as separate processes — and the figures of its report.

Peer (same run, ``--peer``): the thesis' system — its tracker method and its decision
rule (a part is open when q > 0.02, no hysteresis, no uncertainty) — on the same
scenario at the highest α, which the thesis could not run ("the noise in the tracked
configuration leads the behavior to constantly believe that some part of the kitchen has
been left open").

Each row also carries the behaviour's loop figures (``tidy_loop``: robot states dropped,
cycle p99, the largest gap between the simulator's states), the simulator's clock
(``sim_clock``: realtime factor, the wall seconds its clock slipped over host stalls and
how often) and the JSON the load average at the start and the end (the machine is
shared).

Run: ``python bench/kitchen_bench.py --json [--robots pr2 fetch-omni fetch]
[--alphas 0 0.01 0.03] [--interval 30] [--peer]`` (``fetch``: the differential drive)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from kineverse.demos.kitchen import run
from kineverse.sim import Opening

KEYS = ("robot", "alpha", "opened", "closed", "false_triggers", "time_to_close_s",
        "command_rate_hz", "solve_ms", "tracking_error", "sim_reset")  # fmt: skip

#: six parts the robot can push closed from the floor in front of the sink and the oven
PARTS = (
    "sink_area_left_upper_drawer_main_joint",
    "sink_area_trash_drawer_main_joint",
    "sink_area_left_middle_drawer_main_joint",
    "oven_area_area_right_drawer_main_joint",
    "sink_area_left_bottom_drawer_main_joint",
    "fridge_area_lower_drawer_main_joint",
)

THESIS_RULES = ("--confidence", "0", "--open-above", "0.02", "--hold", "0")


def openings(interval: float) -> list[Opening]:
    return [
        Opening(f"iai_kitchen/joints/{p}", 0.3, 3.0 + k * interval) for k, p in enumerate(PARTS)
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--robots", nargs="+", default=["pr2", "fetch-omni", "fetch"])
    parser.add_argument("--alphas", nargs="+", type=float, default=[0.0, 0.01, 0.03])
    parser.add_argument("--interval", type=float, default=30.0, help="sim s between openings")
    parser.add_argument("--realtime-factor", type=float, default=1.0)
    parser.add_argument("--peer", action="store_true", help="also run the thesis' rules")
    parser.add_argument("--out", default=None, help="keep each run's report here")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="kitchen-bench-"))
    scenario = openings(args.interval)
    duration = scenario[-1].t + 1.5 * args.interval  # the last opening gets time too
    runs, peers = [], []
    load_start = [round(x, 2) for x in os.getloadavg()]
    plan = [(r, a, False) for r in args.robots for a in args.alphas]
    if args.peer:
        plan += [(r, max(args.alphas), True) for r in args.robots]
    for robot, alpha, thesis in plan:
        name = f"{robot}_{alpha:g}{'_thesis' if thesis else ''}"
        print(f"kitchen_bench: {name} ...", file=sys.stderr, flush=True)
        report = run(
            robot,
            noise=alpha,
            openings=scenario,
            duration=duration,
            out=out / name,
            realtime_factor=args.realtime_factor,
            record_interval=None,
            progress=False,
            track_options=("--method", "thesis") if thesis else (),
            tidy_options=("--prepare", *(THESIS_RULES if thesis else ())),
        )
        row = {k: report[k] for k in KEYS}
        loop = report.get("tidy", {})
        row["tidy_loop"] = {
            "dropped": loop.get("dropped"),
            "cycle_ms_p99": round(loop.get("cycle_ms", {}).get("p99", 0.0), 3),
            "arrival_gap_ms_max": round(loop.get("arrival_gap_ms", {}).get("max", 0.0), 1),
        }
        row["sim_clock"] = report.get("sim_clock", {})
        row["sim_instabilities"] = report.get("sim_instabilities", 0)
        (peers if thesis else runs).append(row)
        print(f"kitchen_bench: {json.dumps(row)}", file=sys.stderr, flush=True)
    result = {"runs": runs} | ({"thesis_rules_peer": peers} if peers else {})
    result["load_average"] = {"start": load_start, "end": [round(x, 2) for x in os.getloadavg()]}
    print(json.dumps(result) if args.json else json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
