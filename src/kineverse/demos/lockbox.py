"""The lockbox of the thesis (§4.2.1, Fig. 4.17/4.18).

Six DoF a…f. a unlocks when b > 0.4 and c > 0.6; b when d > 0.8; c when d > 0.5 and
e > 1.0; d when e > 0.9; e when f > 1.2; f is free. Locks are velocity constraints in
differentiable logic; the exploration algorithm builds the goal set from the goal a = 1.2
alone, and the QP opens the box.
"""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import Any

from .. import math as km
from ..model import Model, Set, SetConstraint
from ..motion import (
    ControlledValue,
    QPController,
    Recorder,
    RunResult,
    SoftConstraint,
    explore_goals,
    run,
)

NAMES = "abcdef"


def symbols() -> dict[str, km.Symbol]:
    return {n: km.Position(f"lockbox/{n}") for n in NAMES}


def locks(s: dict[str, km.Symbol], *, unsolvable: bool = False) -> dict[str, Any]:
    """The unlock conditions A…E. ``unsolvable``: c needs d ≥ 0.4 but b needs d ≤ 0.2."""
    gt, lt, both = km.gt, km.lt, km.logic_and
    if unsolvable:
        return {
            "A": both(gt(s["b"], 0.4), gt(s["c"], 0.6)),
            "B": lt(s["d"], 0.2),
            "C": gt(s["d"], 0.4),
            "D": gt(s["e"], 0.9),
            "E": gt(s["f"], 1.2),
        }
    return {
        "A": both(gt(s["b"], 0.4), gt(s["c"], 0.6)),
        "B": gt(s["d"], 0.8),
        "C": both(gt(s["d"], 0.5), gt(s["e"], 1.0)),
        "D": gt(s["e"], 0.9),
        "E": gt(s["f"], 1.2),
    }


def lockbox_model(*, unsolvable: bool = False) -> Model:
    """The lockbox as a model: its symbols, lock expressions and constraints."""
    s = symbols()
    lk = locks(s, unsolvable=unsolvable)
    m = Model()
    m.append("create lockbox", Set("lockbox", {"locks": lk, "constraints": {}}))
    speeds = {"a": 0.4, "b": 0.1, "c": 0.1, "d": 0.1, "e": 0.1}
    for n, lock in zip("abcde", "ABCDE", strict=True):
        v = s[n].derivative()
        lower = -speeds[n] * lk[lock] if n == "a" else -speeds[n]  # ȧ ∈ [−0.4A, 0.4A]
        m.append(
            f"lock {n}",
            SetConstraint(f"lockbox/constraints/lock_{n}", lower, speeds[n] * lk[lock], v),
        )
    m.append("f free", SetConstraint("lockbox/constraints/speed_f", -0.4, 0.4, s["f"].derivative()))
    for n, hi in zip("bcde", (0.7, 0.8, 0.9, 1.1), strict=True):
        m.append(f"limit {n}", SetConstraint(f"lockbox/constraints/limit_{n}", 0.0, hi, s[n]))
    return m


def solve(
    *, dt: float = 0.19, iterations: int = 200, unsolvable: bool = False
) -> tuple[list[SoftConstraint], RunResult, Recorder]:
    """Explore the goal set from a = 1.2 and run the QP controller."""
    m = lockbox_model(unsolvable=unsolvable)
    s = symbols()
    constraints = m.constraints_affecting(list(s.values()) + [x.derivative() for x in s.values()])
    state = {x: 0.0 for x in s.values()}
    goal = SoftConstraint("a = 1.2", 1.2, 1.2, s["a"], weight=1.0)
    goals = explore_goals(goal, constraints, state)
    controlled = [ControlledValue(x.derivative(), weight=0.01) for x in s.values()]
    controller = QPController(controlled, constraints, goals, dt=dt)
    recorder = Recorder({**{n: s[n] for n in NAMES}, **m.get("lockbox/locks")})
    result = run(controller, state, iterations=iterations, recorder=recorder)
    return goals, result, recorder


def main(
    out: str | FilePath = "lockbox.png",
    *,
    dt: float = 0.19,
    iterations: int = 200,
    record: str | FilePath | None = None,
) -> dict:
    """Solve the lockbox, write the plot (and with ``record`` an MCAP recording for
    ``kineverse view --replay``), and return a summary."""
    goals, result, recorder = solve(dt=dt, iterations=iterations)
    if record is not None:
        write_run(record, recorder, dt)
    path = recorder.plot(
        out,
        title=f"Lockbox: exploration from a = 1.2, Δt = {dt} s",
        groups=[list(NAMES), list("ABCDE")],
        ylabels=["DoF position", "lock open (1) / locked (0)"],
    )
    opened = {
        k: next((i for i, v in enumerate(recorder.data[k]) if v > 0.5), None) for k in "ABCDE"
    }
    return {
        "figure": str(path),
        "goals": [g.name for g in goals],
        "iterations": result.iterations,
        "reason": result.reason,
        "a": recorder.data["a"][-1],
        "lock_opened_at_iteration": opened,
    }


def write_run(path: str | FilePath, recorder: Recorder, dt: float) -> int:
    """The run as an MCAP recording of the lockbox's bodies (one sample per iteration)."""
    from ..interop.mcap import write_recording
    from .lockbox_scene import add_lockbox_bodies

    s = symbols()
    model = lockbox_model()
    add_lockbox_bodies(model, s)
    steps = len(recorder.data["a"])
    samples = ((k * dt, {s[n]: recorder.data[n][k] for n in NAMES}) for k in range(steps))
    return write_recording(path, model, samples)
