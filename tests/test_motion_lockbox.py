"""The QP controller on the lockbox (thesis §4.2.1) and its building blocks."""

import numpy as np
import pytest

import kineverse.math as km
from kineverse.demos import lockbox
from kineverse.errors import QPError
from kineverse.model import Constraint
from kineverse.motion import (
    ControlledValue,
    Integrator,
    QPController,
    SoftConstraint,
    collect_problem,
    run,
)


@pytest.fixture(scope="module")
def solved():
    return lockbox.solve(dt=0.19, iterations=200)


def test_exploration_generates_the_goal_plus_one_unlock_goal_per_lock(solved):
    goals, _, _ = solved
    assert goals[0].name == "a = 1.2"
    unlocked = sorted(g.name.split("lock_")[1][0] for g in goals[1:])
    assert unlocked == list("abcde")


def test_the_locks_open_in_order_e_d_then_b_and_c_then_a(solved):
    _, result, rec = solved
    opened = {k: next(i for i, v in enumerate(rec.data[k]) if v > 0.5) for k in "ABCDE"}
    assert opened["E"] < opened["D"] < min(opened["B"], opened["C"])
    assert max(opened["B"], opened["C"]) < opened["A"]
    assert result.reason == "goals met" and result.iterations <= 200
    assert rec.data["a"][-1] == pytest.approx(1.2, abs=1e-3)


def test_bounds_are_respected_all_along(solved):
    _, _, rec = solved
    for name, hi in zip("bcde", (0.7, 0.8, 0.9, 1.1), strict=True):
        assert max(rec.data[name]) <= hi + 1e-9 and min(rec.data[name]) >= -1e-9
    a = np.array(rec.data["a"])
    assert np.all(np.abs(np.diff(a)) <= 0.4 * 0.19 + 1e-9)  # ȧ ≤ 0.4


def test_with_dt_0_1_two_hundred_iterations_are_not_enough():
    _, result, rec = lockbox.solve(dt=0.1, iterations=200)
    assert result.reason == "iteration limit" and rec.data["a"][-1] < 1.2 - 1e-3


def test_position_goals_become_velocity_bounds_through_dt():
    q = km.Position("qp/q")
    ctrl = QPController(
        [ControlledValue(q.derivative(), -1.0, 1.0, 0.01)],
        {"limit": Constraint(-1.0, 0.5, q)},
        [SoftConstraint("goal", 2.0, 2.0, q, 1.0)],
        dt=0.1,
    )
    command = ctrl.solve({q: 0.45})
    assert command[q.derivative()] == pytest.approx((0.5 - 0.45) / 0.1, abs=1e-6)
    result = run(ctrl, {q: 0.0}, iterations=50)
    assert result.state[q] == pytest.approx(0.5, abs=1e-6)  # held by the hard limit
    assert result.reason == "no progress"


def test_the_time_step_and_parameters_are_inputs_of_each_solve():
    q, target = km.Position("dt/q"), km.Position("dt/target")  # target: a parameter
    ctrl = QPController(
        [ControlledValue(q.derivative(), -10.0, 10.0, weight=0.01)],
        {"limit": Constraint(-1.0, 0.5, q)},
        [SoftConstraint("reach", target, target, q, weight=1.0)],
        dt=0.1,
    )
    qd = q.derivative()
    assert ctrl.solve({q: 0.0, target: 2.0})[qd] == pytest.approx(5.0, rel=1e-6)
    assert ctrl.solve({q: 0.0, target: 2.0}, dt=0.5)[qd] == pytest.approx(1.0, rel=1e-6)
    assert ctrl.solve({q: 0.0, target: -0.2}, dt=0.5)[qd] == pytest.approx(-0.4, rel=2e-2)
    assert ctrl.last_matrices["uA"].ravel()[0] == pytest.approx(1.0)  # (0.5 − 0)/0.5
    with pytest.raises(QPError):
        ctrl.solve({q: 0.0}, dt=0.0)


def test_wheel_velocities_drive_through_augmented_gradients():
    from kineverse.kinematics import DiffDriveJoint

    base = DiffDriveJoint(
        "qp/base", "world", "qp/link", wheel_radius=0.05, wheel_separation=0.4, wheel_speed=10.0
    )
    x, _, _ = base.coordinates()
    wl, wr = base.wheels
    ctrl = QPController(
        [ControlledValue(wl, -10, 10, 0.01), ControlledValue(wr, -10, 10, 0.01)],
        base.constraints,
        [SoftConstraint("x = 1", 1.0, 1.0, x, 1.0)],
        dt=0.1,
    )
    rules = {s: km.tangent(e) for s, e in zip(base.dofs(), base.coordinates(), strict=True)}
    result = run(
        ctrl, {s: 0.0 for s in base.dofs()}, iterations=200, integrator=Integrator(0.1, rules)
    )
    assert result.state[base.dofs()[0]] == pytest.approx(1.0, abs=1e-3)
    assert abs(result.state[base.dofs()[1]]) < 1e-9  # straight ahead: both wheels alike


def test_crossing_bounds_raise_a_typed_error_naming_the_rows():
    q = km.Position("qp/r")
    ctrl = QPController([ControlledValue(q.derivative(), 1.0, -1.0)], {}, [], dt=0.1)
    with pytest.raises(QPError, match="qp/r__velocity") as info:
        ctrl.solve({q: 0.0})
    assert info.value.rows == ("qp/r__velocity",)


def test_collect_problem_follows_the_constraints_into_the_locks():
    m = lockbox.lockbox_model()
    s = lockbox.symbols()
    values, constraints = collect_problem(m, [s["a"]])
    assert {v.symbol.dof for v in values} == {f"lockbox/{n}" for n in "abcdef"}
    assert len(constraints) == 10


def test_the_case_the_thesis_could_not_solve():
    # c needs d ≥ 0.4, b needs d ≤ 0.2. b is unlocked at the start, so the controller
    # moves it while d is still low and the box opens; reported in the issue notes.
    _, result, rec = lockbox.solve(dt=0.19, iterations=300, unsolvable=True)
    assert result.reason == "goals met"
    assert rec.data["B"][-1] == pytest.approx(0.0) and rec.data["b"][-1] > 0.4


@pytest.mark.parametrize("solver", ["daqp", "proxsuite", "osqp"])
def test_every_solver_opens_the_lockbox(solver):
    m = lockbox.lockbox_model()
    s = lockbox.symbols()
    cons = m.constraints_affecting([*s.values(), *(x.derivative() for x in s.values())])
    state = {x: 0.0 for x in s.values()}
    from kineverse.motion import explore_goals

    goals = explore_goals(SoftConstraint("a = 1.2", 1.2, 1.2, s["a"], 1.0), cons, state)
    ctrl = QPController(
        [ControlledValue(x.derivative(), weight=0.01) for x in s.values()],
        cons,
        goals,
        dt=0.19,
        solver=solver,
        backend="casadi",
    )
    result = run(ctrl, state, iterations=200)
    assert result.reason == "goals met"
    assert result.state[s["a"]] == pytest.approx(1.2, abs=1e-3)


def test_unknown_solvers_are_named():
    q = km.Position("qp/s")
    ctrl = QPController([ControlledValue(q.derivative())], {}, [], solver="cplex")
    with pytest.raises(QPError, match="unknown QP solver 'cplex'"):
        ctrl.solve({q: 0.0})
