import numpy as np
import pytest

import kineverse.math as km
from kineverse.demos import fourbar
from kineverse.errors import KineverseError
from kineverse.motion import ConfigurationSolver


def test_four_bar_stays_closed_over_a_full_revolution():
    rows = fourbar.sweep(360)
    assert np.max(rows[:, 3]) <= 1e-9
    for t, phi, _, _ in rows:
        wrapped = np.angle(np.exp(1j * (t + phi - fourbar.coupler_angle(t))))
        assert abs(wrapped) < 1e-9


def test_an_impossible_loop_is_reported():
    q = km.Position("loop/q")
    s = ConfigurationSolver([km.cos(q) - 2.0], [q])
    with pytest.raises(KineverseError, match="does not close"):
        s.solve({q: 0.1})
