"""The viewer's server side without a browser: it follows model changes, reads each mesh
file once, limits its sliders, and fails with typed errors."""

from __future__ import annotations

import socket
import time

import pytest

pytest.importorskip("viser")

import kineverse.math as km
from kineverse.cli import main
from kineverse.kinematics import Box, RigidBody, Shape, load_urdf
from kineverse.model import Create, Model
from kineverse.viewer import Viewer, slider_range
from robots import URDFS


def wait_for(condition, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


def test_a_model_change_adds_and_removes_frames_and_reuses_the_meshes():
    model = Model()
    load_urdf(model, URDFS["pr2"])
    with Viewer(model, port=0) as viewer:
        assert wait_for(lambda: viewer.rebuilds == 1 and viewer.updates >= 1)
        frames, files = len(viewer.nodes.nodes), viewer.assets.files_read
        assert files > 10 and len(viewer.panel.sliders) == len(viewer.poses.symbols)
        box = RigidBody(visuals=(Shape(Box((0.2, 0.2, 0.2))),))
        model.append("marker", Create("marker", box))
        model.dispatch_events()
        assert wait_for(lambda: viewer.rebuilds == 2 and len(viewer.nodes.nodes) == frames + 1)
        assert viewer.assets.files_read == files  # the PR2's meshes were not read again
        model.remove("marker")
        model.dispatch_events()
        assert wait_for(lambda: viewer.rebuilds == 3 and len(viewer.nodes.nodes) == frames)


def test_sliders_stay_within_the_limits_and_values_are_clamped_to_them():
    model = Model()
    load_urdf(model, URDFS["pr2"])
    torso = km.Position("pr2/joints/torso_lift_joint")
    lo, hi = model.bounds(torso)
    assert slider_range(model, torso) == (lo, hi)
    assert slider_range(model, km.Position("nowhere/joints/theta")) == pytest.approx(
        (-3.141592653589793, 3.141592653589793)
    )
    assert slider_range(model, km.Position("nowhere/joints/x")) == (-2.0, 2.0)
    with Viewer(model, port=0) as viewer:
        assert wait_for(lambda: viewer.updates >= 1)
        assert viewer.values[torso] == lo  # 0 is below the torso's lower limit
        slider = viewer.panel.sliders[torso]
        assert (slider.min, slider.max) == (lo, hi)


def test_a_taken_port_moves_the_viewer_to_a_free_one_and_its_url_says_so():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen()
    port = s.getsockname()[1]
    try:
        with Viewer(Model(), port=port) as viewer:  # viser tries the next ports
            assert viewer.url.startswith("http://127.0.0.1:")
            assert viewer.url != f"http://127.0.0.1:{port}"
    finally:
        s.close()


def test_view_needs_exactly_one_source(capsys):
    assert main(["view"]) == 1
    assert "exactly one of FILE, --world W or --replay FILE" in capsys.readouterr().err
    assert main(["view", "missing.urdf"]) == 1
    assert "no such file" in capsys.readouterr().err
    assert main(["view", "--replay", "missing.mcap"]) == 1
    assert "missing.mcap" in capsys.readouterr().err
