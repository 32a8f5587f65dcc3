"""QP parameters: values given per cycle (observations, contact points) without recompiling."""

import numpy as np
import pytest

import kineverse.math as km
from kineverse.errors import QPError
from kineverse.model import Constraint
from kineverse.motion import ControlledValue, QPController, SoftConstraint, run


def _controller():
    q, goal = km.Position("qp_param/q"), km.Position("qp_param/goal")
    controller = QPController(
        [ControlledValue(q.derivative(), -1.0, 1.0, weight=0.01)],
        {"limit": Constraint(-1.0, 1.0, q)},
        [SoftConstraint("reach", 0.0, 0.0, q - goal, weight=1.0)],
        dt=0.5,
        parameters=[goal],
    )
    return controller, q


def test_a_parameter_moves_the_goal_without_recompiling():
    controller, q = _controller()
    function = controller._function
    assert controller.state_symbols == (q,)
    for goal in (0.3, -0.4, 0.8):
        result = run(controller, {q: 0.0}, iterations=50, parameters=np.array([goal]))
        assert result.reason == "goals met"
        assert abs(result.state[q] - goal) < 2e-3
    assert controller._function is function
    m = controller.matrices({q: 0.2}, parameters={km.Position("qp_param/goal"): 0.6})
    assert m["uA"][-1] == pytest.approx((0.6 - 0.2) / 0.5)
    assert controller.last_matrices  # kept from the last solve


def test_missing_or_misshapen_parameters_are_typed_errors():
    controller, q = _controller()
    with pytest.raises(QPError, match="parameters"):
        controller.solve({q: 0.0})
    with pytest.raises(QPError, match="expected 1 parameter"):
        controller.solve({q: 0.0}, parameters=[1.0, 2.0])
