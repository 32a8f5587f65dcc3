"""QP controller benchmark: per-iteration time (matrices + solve + integration) of the
lockbox controller and of a 40-joint, 20-task QP, with DAQP, proxsuite and OSQP in the
same run.

Run: ``python bench/qp_bench.py [--json]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

import kineverse.math as km
from kineverse.demos import lockbox
from kineverse.model import Constraint
from kineverse.motion import (
    ControlledValue,
    Integrator,
    QPController,
    SoftConstraint,
    explore_goals,
)

SOLVERS = ("daqp", "proxsuite", "osqp")


def per_iteration_us(controller: QPController, state: dict, iterations: int) -> float:
    integrator = Integrator(controller.dt)
    controller.solve(state)  # set up the solver workspace
    times = []
    for _ in range(iterations):
        start = time.perf_counter()
        command = controller.solve(state)
        state = integrator.step(state, command)
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e6


def lockbox_controller(solver: str) -> tuple[QPController, dict]:
    m = lockbox.lockbox_model()
    s = lockbox.symbols()
    cons = m.constraints_affecting(list(s.values()) + [x.derivative() for x in s.values()])
    state = {x: 0.0 for x in s.values()}
    goals = explore_goals(SoftConstraint("a = 1.2", 1.2, 1.2, s["a"], 1.0), cons, state)
    controlled = [ControlledValue(x.derivative(), weight=0.01) for x in s.values()]
    return QPController(controlled, cons, goals, dt=0.19, solver=solver), state


def chain_controller(solver: str, joints: int = 40, tasks: int = 20) -> tuple[QPController, dict]:
    rng = np.random.default_rng(0)
    qs = [km.Position(f"chain/q{i}") for i in range(joints)]
    pose = np.eye(4)
    poses = []
    for q in qs:
        axis = rng.normal(size=3)
        pose = pose @ km.translation(0.0, 0.0, 0.05) @ km.axis_angle(axis, q)
        poses.append(pose)
    limits = {f"limit {i}": Constraint(-2.5, 2.5, q) for i, q in enumerate(qs)}
    goals = []
    for t in range(tasks):  # 20 one-dimensional tasks on points along the chain
        link = poses[(t + 1) * joints // tasks - 1]
        coordinate = km.position_of(link)[t % 3]
        target = float(rng.uniform(-0.2, 0.2))
        goals.append(SoftConstraint(f"task {t}", target, target, coordinate, 1.0))
    controlled = [ControlledValue(q.derivative(), -1.0, 1.0, 0.01) for q in qs]
    state = {q: float(v) for q, v in zip(qs, rng.uniform(-0.5, 0.5, joints), strict=True)}
    return QPController(controlled, limits, goals, dt=0.05, solver=solver), state


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--iterations", type=int, default=200)
    args = parser.parse_args()
    report: dict = {"lockbox_iteration_us": {}, "qp40_iteration_us": {}}
    for solver in SOLVERS:
        ctrl, state = lockbox_controller(solver)
        report["lockbox_iteration_us"][solver] = per_iteration_us(ctrl, state, args.iterations)
        ctrl, state = chain_controller(solver)
        report["qp40_iteration_us"][solver] = per_iteration_us(ctrl, state, args.iterations)
    ctrl, state = chain_controller("daqp")
    ctrl.matrices(state)
    start = time.perf_counter()
    for _ in range(args.iterations):
        ctrl.matrices(state)
    report["qp40_matrices_us"] = (time.perf_counter() - start) / args.iterations * 1e6
    report["qp40_shape"] = {"variables": ctrl._n, "rows": ctrl._m}
    print(json.dumps(report) if args.json else json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
