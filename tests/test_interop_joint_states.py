"""Joint-state messages read by the viewer and the recorder: short names, paths, symbols."""

import json

import kineverse.math as km
from kineverse.interop._joint_states import read_joint_state


def test_short_joint_names_paths_and_symbol_names_are_read():
    torso = km.Position("pr2/joints/torso_lift_joint")
    other = km.Position("pr2/joints/head_pan_joint")
    vx = km.Velocity("x")  # a symbol some model of this process has
    payload = json.dumps(
        {
            "v": 2,
            "name": ["torso_lift_joint", "pr2/joints/head_pan_joint", "x__velocity", "nope/"],
            "position": [0.2, 0.5, 1.0, 3.0],
        }
    ).encode()
    values = read_joint_state(payload, [torso, other])
    assert values[torso] == 0.2 and values[other] == 0.5
    assert values[vx] == 1.0


def test_names_no_model_has_make_no_symbols():
    """A peer's joint states must not add symbols that live as long as the process."""
    from kineverse.math import _symbols

    before = len(_symbols._by_key)
    names = [f"stranger{i}__position" for i in range(100)] + [f"short{i}" for i in range(100)]
    payload = json.dumps({"v": 2, "name": names, "position": [0.0] * len(names)}).encode()
    assert read_joint_state(payload, []) == {}
    assert len(_symbols._by_key) == before
