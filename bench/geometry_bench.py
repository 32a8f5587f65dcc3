"""Geometry benchmark: the PR2 standing in the IAI kitchen as one coal scene.

build (model → coal scene), update (all moving poses evaluated and pushed into coal), one
pair query (gripper finger ↔ drawer handle), and all pairs closer than 0.3 m after every
moving body moved (every joint of robot and kitchen at a new random value), after only the
robot moved (``_robot_moved``: furniture pairs keep their relative pose and reuse their last
exact result) and with nothing moved (``_unchanged``). Medians.

"Relevant" pairs (``relevant_*``): the same queries honouring the default collision rules
plus the PR2's generated rules (``collision_rules(model, "pr2", samples=1000)``), in a
scene whose kitchen meshes are convex decompositions where their measured error allows
(``mesh_modes={"kitchen": "auto"}``: p99 ≤ 2 mm, else — or where CoACD takes longer than
``--decompose-timeout`` — the BVH); the ``_bvh`` keys are the same with every kitchen mesh
a BVH. The peer (``coal_floor_relevant*``) is coal's own distance calls, in a bare loop,
for the object pairs a box-culled query asks (the candidate body pairs' convex parts
whose world boxes are within 0.3 m), timed on the same states, alternately before and
after the query (neither gets the other's warm caches every time);
``relevant_coal_calls``: how many calls the query itself made (its branch and bound
skips parts that cannot be nearer than the pair's best).
``decomposition_error_mm``: |d_parts − d_mesh| over the query points of every kitchen mesh
decomposed by "auto" (pooled);
``avoidance_iteration_us``: one cycle of the PR2 reaching into the open drawer with
collision-avoidance rows (poses, rows, QP solve; ``kineverse.demos.drawer_reach``), the
kitchen "auto" as above (``_bvh``: as BVHs); ``avoidance_min_distance_mm``: the smallest
exact arm–kitchen distance over the reach (d_min = 20 mm).
The first run decomposes the kitchen (~20 s; cached on disk afterwards).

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
from fk_bench import ROBOTS
from kineverse.demos import drawer_reach
from kineverse.geometry import CollisionScene, MeshCache, collision_rules
from kineverse.kinematics import Mesh, SetCollisionRules, load_urdf
from kineverse.model import Model, Set

#: The clock of every timing: wall time, or the thread's CPU time with ``--cpu``.
CLOCK = [time.perf_counter]


def median_time(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    """Median time of ``fn()`` over ``repeat`` runs [s] on :data:`CLOCK`."""
    clock = CLOCK[0]
    times = []
    for _ in range(repeat):
        start = clock()
        fn()
        times.append(clock() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument(
        "--decompose-timeout",
        type=float,
        default=120.0,
        help="seconds CoACD may take per kitchen mesh not yet decomposed (the first run "
        "decomposes them, ~20 s in all; cached on disk afterwards); slower ones use the BVH",
    )
    parser.add_argument(
        "--cpu",
        action="store_true",
        help="time with the thread's CPU time instead of wall time (on a loaded machine: the "
        "work itself, without the waits for a core)",
    )
    args = parser.parse_args()
    if args.cpu:
        CLOCK[0] = time.thread_time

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
    relevant = relevant_figures(model, states, robot, args.decompose_timeout)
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
        **relevant,
    }
    print(json.dumps(report) if args.json else json.dumps(report, indent=2))


def relevant_figures(model: Model, states: np.ndarray, robot: np.ndarray, timeout: float) -> dict:
    """The relevant-pairs, decomposition and avoidance figures (see the module doc)."""
    start = time.perf_counter()
    rules = collision_rules(model, "pr2", samples=1000)
    rules_s = time.perf_counter() - start
    model.append("collision rules pr2", SetCollisionRules("pr2", rules))
    out = {"collision_rules_s": rules_s, "collision_rules_disabled": rules.counts()}
    cache = MeshCache(timeout=timeout)
    scene = CollisionScene(model, mesh_modes={"kitchen": "auto"}, cache=cache, on_error="warn")
    out.update(relevant_timings(scene, states, robot, ""))
    out.update(relevant_timings(CollisionScene(model, cache=cache), states, robot, "_bvh"))
    meshes = {
        (shape.geometry.filename, shape.geometry.scale)
        for body, link in model.get("kitchen").links.items()
        for shape in link.collisions
        if isinstance(shape.geometry, Mesh)
    }
    errors, decomposed_count = [], 0
    for filename, scale in sorted(meshes):
        mesh = Mesh(filename, scale=scale)
        if cache.chosen_mode(mesh, "auto") == "decomposition":
            decomposed_count += 1
            errors.append(cache.decomposition(mesh).errors)
    error_mm = np.abs(np.concatenate(errors)) * 1e3 if errors else np.zeros(1)
    out["decomposition_error_mm"] = {
        "p50": float(np.percentile(error_mm, 50)),
        "p99": float(np.percentile(error_mm, 99)),
        "max": float(error_mm.max()),
    }
    out["decomposed_meshes"] = f"{decomposed_count} of {len(meshes)} kitchen meshes"
    for suffix, mode in (("", "auto"), ("_bvh", "bvh")):
        reach = drawer_reach.world(mesh_modes={"kitchen": mode})
        run_ = drawer_reach.reach(*reach, iterations=200, clock=CLOCK[0])
        out[f"avoidance_iteration{suffix}_us"] = float(np.median(run_["cycle_us"]))
        out[f"avoidance_min_distance{suffix}_mm"] = float(min(run_["min_distance"]) * 1e3)
    return out


def relevant_timings(
    scene: CollisionScene, states: np.ndarray, robot: np.ndarray, suffix: str
) -> dict:
    """Relevant pairs < 0.3 m after everything / the robot moved, and coal's own calls
    for the same object pairs on the same states (alternately before and after)."""
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.enable_signed_distance = True

    def floor(pairs: list) -> float:
        def run() -> None:
            for oa, ob in pairs:
                result.clear()
                coal.distance(oa, ob, request, result)

        return median_time(run, 1)

    timings: dict[str, list[float]] = {"moved": [], "robot": [], "floor": [], "floor_robot": []}
    calls = []
    for n, state in enumerate(states):
        for kind, moved in (("moved", state), ("robot", np.where(robot, state, states[0]))):
            if kind == "robot" and n == 0:
                continue
            scene.update(moved)
            pairs = object_pairs(scene, 0.3)
            peer = "floor" if kind == "moved" else "floor_robot"
            if n % 2:
                timings[peer].append(floor(pairs))
            timings[kind].append(median_time(lambda: scene.pairs_within(0.3), 1))
            if kind == "robot":
                calls.append(scene._queries.calls)
            if not n % 2:
                timings[peer].append(floor(pairs))
    ms = {k: statistics.median(v) * 1e3 for k, v in timings.items()}
    return {
        f"relevant_pairs_within_0_3m{suffix}_ms": ms["moved"],
        f"relevant_pairs_within_0_3m_robot_moved{suffix}_ms": ms["robot"],
        f"relevant_pairs{suffix}": len(scene.pairs_within(0.3)),
        f"coal_floor_relevant{suffix}_ms": ms["floor"],
        f"coal_floor_relevant_robot_moved{suffix}_ms": ms["floor_robot"],
        f"relevant_object_pairs{suffix}": len(object_pairs(scene, 0.3)),
        f"relevant_coal_calls_robot_moved{suffix}": int(statistics.median(calls)),
    }


def object_pairs(scene: CollisionScene, distance: float) -> list[tuple[object, object]]:
    """The coal object pairs a relevant query asks: of the candidate body pairs, the
    objects (convex parts) whose world boxes are closer than ``distance``."""
    out = []
    for a, b in scene.candidates(distance):
        for oa in scene.objects(a):
            for ob in scene.objects(b):
                ba, bb = oa.getAABB(), ob.getAABB()
                gap = np.maximum(
                    np.asarray(ba.min_) - np.asarray(bb.max_),
                    np.asarray(bb.min_) - np.asarray(ba.max_),
                ).max()
                if gap < distance or len(scene.objects(a)) * len(scene.objects(b)) == 1:
                    out.append((oa, ob))
    return out


if __name__ == "__main__":
    main()
