"""Geometry benchmark: the PR2 standing in the IAI kitchen as one coal scene.

build (model → coal scene), update (all moving poses evaluated and pushed into coal), one
pair query (gripper finger ↔ drawer handle), and all pairs closer than 0.3 m after every
moving body moved (every joint of robot and kitchen at a new random value), after only the
robot moved (``_robot_moved``: furniture pairs keep their relative pose and reuse their last
exact result) and with nothing moved (``_unchanged``). Medians.

Run: ``python bench/geometry_bench.py [--json]``
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
import time
import warnings

import coal
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import kineverse.math as km
from _timing import median_time
from fk_bench import ROBOTS
from kineverse.geometry import CollisionScene
from kineverse.kinematics import load_urdf
from kineverse.model import Model, Set


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()

    model = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(model, ROBOTS["kitchen"][0], prefix="kitchen", copy_visuals_to_collisions=True)
        load_urdf(model, ROBOTS["pr2"][0], prefix="pr2")
    model.insert_after(
        "create pr2/links/base_footprint",
        "place pr2",
        Set("pr2/links/base_footprint/pose", km.translation(0.55, 0.8, 0)),
    )
    start = time.perf_counter()
    scene = CollisionScene(model)
    build = time.perf_counter() - start
    rng = np.random.default_rng(0)
    states = rng.uniform(-0.3, 0.3, (args.repeat, len(scene.symbols)))
    update = statistics.median(median_time(lambda s=s: scene.update(s), 1) for s in states) * 1e6
    a, b = (
        "pr2/links/r_gripper_r_finger_tip_link",
        "kitchen/links/sink_area_left_upper_drawer_handle",
    )
    pair = median_time(lambda: scene.closest_points(a, b), args.repeat * 5) * 1e6

    def pairs_after_moving(state: np.ndarray, between=None) -> float:
        scene.update(state)  # untimed: every moving body has a new pose
        return median_time(lambda: scene.pairs_within(0.3, between=between), 1)

    pairs = statistics.median(pairs_after_moving(s) for s in states) * 1e3
    robot_env = statistics.median(pairs_after_moving(s, ("pr2", "kitchen")) for s in states) * 1e3
    robot_self = statistics.median(pairs_after_moving(s, ("pr2", "pr2")) for s in states) * 1e3
    unchanged = median_time(lambda: scene.pairs_within(0.3), args.repeat) * 1e3
    # the usual control-loop case: the robot moves, the furniture's joints stay put
    robot = np.array([s.dof.startswith("pr2") for s in scene.symbols])

    def robot_moved(state: np.ndarray) -> float:
        moved = np.where(robot, state, states[0])
        return pairs_after_moving(moved)

    robot_only = statistics.median(robot_moved(s) for s in states[1:]) * 1e3

    # the peer: coal's own calls alone for the same AABB candidates after everything
    # moved (no Python around them but the loop): the floor for any Python use of coal
    def coal_loop(state: np.ndarray, robot_pairs_only: bool = False) -> float:
        scene.update(state)
        pairs = [
            (oa, ob)
            for a, b in scene.candidates(0.3)
            if not robot_pairs_only or "pr2" in (a[0], b[0])
            for oa in scene.objects(a)
            for ob in scene.objects(b)
        ]
        request, result = coal.DistanceRequest(), coal.DistanceResult()
        request.enable_signed_distance = True

        def run() -> None:
            for oa, ob in pairs:
                result.clear()
                coal.distance(oa, ob, request, result)

        return median_time(run, 1)

    coal_only = statistics.median(coal_loop(s) for s in states) * 1e3
    # ... and for the pairs with a robot body (what moves when only the robot moves)
    coal_robot = statistics.median(coal_loop(s, True) for s in states) * 1e3
    report = {
        "bodies": len(scene.bodies),
        "build_s": build,
        "update_us": update,
        "pair_query_us": pair,
        "pairs_within_0_3m_ms": pairs,
        "pairs_within_0_3m_robot_moved_ms": robot_only,
        "coal_distance_calls_only_ms": coal_only,
        "coal_distance_calls_robot_pairs_ms": coal_robot,
        "pairs_within_0_3m_unchanged_ms": unchanged,
        "pairs_within_0_3m_robot_kitchen_ms": robot_env,
        "pairs_within_0_3m_robot_self_ms": robot_self,
        "pairs_found": len(scene.pairs_within(0.3)),
        "symbols": len(scene.symbols),
    }
    print(json.dumps(report) if args.json else json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
