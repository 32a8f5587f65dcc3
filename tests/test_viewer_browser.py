"""The web viewer in a real headless Chromium: the robot is drawn, a slider moved in the
page moves the link, a change on the model server shows up, nothing leaves 127.0.0.1."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("viser")
pytest.importorskip("playwright")

import kineverse.math as km
from browser import (
    CHROMIUM,
    Page,
    changed,
    chromium,
    drawn,
    scene_region,
    wait_changed,
    wait_drawn,
)
from kineverse.kinematics import load_urdf
from kineverse.model import Model
from kineverse.viewer import Viewer
from robots import URDFS
from test_network import connected, wait_for

if not CHROMIUM.exists():  # .ci/run installs it (apt-get install -y chromium)
    pytest.skip("Debian's chromium is not installed", allow_module_level=True)


@pytest.fixture(scope="module")
def browser():
    with chromium() as context:
        yield context


@pytest.fixture
def pr2_viewer():
    model = Model()
    load_urdf(model, URDFS["pr2"])
    viewer = Viewer(model, port=0)
    try:
        yield viewer
    finally:
        viewer.close()


def open_page(browser, viewer, status="update"):
    page = Page(browser, viewer.url)
    assert page.wait_for_status(status), f"no status {status!r}: {page.status()!r}"
    return page


def only_local(page):
    local = ("http://127.0.0.1", "ws://127.0.0.1", "blob:http://127.0.0.1", "data:")
    return [u for u in page.requests if not u.startswith(local)]


def test_the_pr2_is_drawn_and_a_slider_moved_in_the_page_moves_its_torso(
    browser, pr2_viewer, tmp_path
):
    page = open_page(browser, pr2_viewer)
    try:
        before = wait_drawn(page, 3000)
        page.save(tmp_path / "pr2.png")
        robot = drawn(scene_region(before))
        assert robot.sum() > 3000  # the arm's pixels, not the white background and grid
        ys, xs = np.nonzero(robot)
        h, w = robot.shape
        assert 0.2 * w < xs.mean() < 0.9 * w and 0.2 * h < ys.mean() < 0.8 * h  # in view

        torso = km.Position("pr2/joints/torso_lift_joint")
        _, hi = pr2_viewer.model.bounds(torso)
        sliders = page.page.get_by_role("slider")
        index = list(pr2_viewer.panel.sliders).index(torso)
        sliders.nth(index).focus()
        page.page.keyboard.press("End")  # the thumb to its maximum, as a user does
        assert wait_for(lambda: abs(pr2_viewer.values[torso] - hi) < 1e-9)
        after = wait_changed(page, before, 1500)
        page.save(tmp_path / "pr2_torso_up.png")
        moved = changed(scene_region(before), scene_region(after))
        assert moved.sum() > 1500  # the upper body rose by 0.31 m
        assert only_local(page) == []
    finally:
        page.close()


@pytest.fixture
def endpoint():
    from kineverse.network import free_endpoint

    return free_endpoint()


@pytest.fixture
def world(endpoint):
    """A model server and a live viewer in their own Zenoh sessions on loopback."""
    from kineverse.network import ModelServer, open_session
    from kineverse.viewer import LiveViewer

    server_session = open_session(listen=[endpoint])
    viewer_session = open_session(connect=[endpoint])
    client_session = open_session(connect=[endpoint])
    for session in (viewer_session, client_session):  # not a fixed sleep: a loaded machine
        assert connected(server_session, session)
    server = ModelServer(server_session, "view")
    viewer = None
    try:
        viewer = LiveViewer(viewer_session, "view", port=0)
        yield server, viewer, client_session
    finally:
        if viewer is not None:
            viewer.close()
        server.close()
        for session in (client_session, viewer_session, server_session):
            session.close()


def upload(session, file, **kwargs):
    from kineverse.model import Append
    from kineverse.network import ModelClient

    scratch = Model()
    load_urdf(scratch, file, **kwargs)
    client = ModelClient(session, "view")
    try:
        return client.submit([Append(t, op) for t, op in scratch.operations])
    finally:
        client.close()


def test_a_live_world_shows_uploads_and_removals_and_shares_joint_states(browser, world, tmp_path):
    import json

    from kineverse.model import Delete
    from kineverse.network import ModelClient, joint_state_message

    server, viewer, session = world
    upload(session, URDFS["testbot"], prefix="bot")
    page = open_page(browser, viewer, status=f"version {server.model.version}")
    try:
        first = wait_drawn(page, 1000)
        page.save(tmp_path / "live_one.png")
        assert drawn(scene_region(first)).sum() > 1000

        # a second robot uploaded while the page is open appears without a reload
        version = upload(session, URDFS["pr2"], prefix="pr2")
        assert page.wait_for_status(f"version {version}", timeout=60.0)
        second = wait_changed(page, first, 1000)
        page.save(tmp_path / "live_two.png")
        assert changed(scene_region(first), scene_region(second)).sum() > 1000

        # sliders publish on the frame publisher's stream ...
        heard = []
        sub = session.declare_subscriber(
            viewer.mirror.keys.joint_states,
            lambda s: heard.append(json.loads(s.payload.to_bytes())),
        )
        joint1 = km.Position("pr2/joints/torso_lift_joint")
        slider = page.page.get_by_role("slider").nth(list(viewer.panel.sliders).index(joint1))
        slider.focus()
        page.page.keyboard.press("End")
        assert wait_for(lambda: any(joint1.name in m["name"] for m in heard))
        sub.undeclare()

        # ... and follow other publishers
        joint2 = km.Position("pr2/joints/head_pan_joint")
        pub = session.declare_publisher(viewer.mirror.keys.joint_states)
        assert wait_for(
            lambda: pub.put(joint_state_message({joint2: 1.0})) or viewer.values.get(joint2) == 1.0
        )
        pub.undeclare()
        assert wait_for(lambda: abs(viewer.panel.sliders[joint2].value - 1.0) < 1e-9)

        # removing the PR2's operations removes it from the view
        client = ModelClient(session, "view")
        try:
            tags = [t for t in server.model.tags if t.startswith("create pr2") or " pr2/" in t]
            version = client.submit([Delete(t) for t in reversed(tags)])
        finally:
            client.close()
        assert page.wait_for_status(f"version {version}", timeout=60.0)
        assert wait_for(lambda: not any(str(p).startswith("pr2") for p in viewer.nodes.nodes))
        third = wait_changed(page, second, 1000)
        assert changed(scene_region(second), scene_region(third)).sum() > 1000
        assert only_local(page) == []
    finally:
        page.close()


def move_slider(page, viewer, symbol, key="End"):
    """Move ``symbol``'s slider in the page as a user does (focus, then a key)."""
    slider = page.page.get_by_role("slider").nth(list(viewer.panel.sliders).index(symbol))
    slider.focus()
    page.page.keyboard.press(key)
    handle = viewer.panel.sliders[symbol]
    target = handle.max if key == "End" else handle.min
    assert wait_for(lambda: abs(viewer.values.get(symbol, 0.0) - target) < 1e-9)


def test_base_joints_uploaded_and_inserted_live_get_sliders_that_move_the_robot(
    browser, world, endpoint, tmp_path
):
    import json
    import subprocess
    import sys

    from kineverse.kinematics import Connect, OmniBaseJoint
    from kineverse.model import Create, InsertAfter, Path
    from kineverse.network import ModelClient

    server, viewer, session = world
    page = open_page(browser, viewer)  # an empty world, open in the browser
    try:
        # kineverse upload ... --base omni while the viewer runs
        cmd = [sys.executable, "-m", "kineverse", "upload", str(URDFS["testbot"]), "--prefix"]
        cmd += ["bot", "--base", "omni", "--world", "view", "--connect", endpoint]
        cmd += ["--timeout", "60"]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        version = json.loads(done.stdout)["version"]
        assert page.wait_for_status(f"version {version}", timeout=60.0)
        first = wait_drawn(page, 1000)
        page.save(tmp_path / "omni_uploaded.png")
        x = km.Position("bot/joints/base/x")
        assert wait_for(lambda: x in viewer.panel.sliders)
        move_slider(page, viewer, x)  # to +2 m: the robot drives across the floor
        moved = wait_changed(page, first, 1000)
        page.save(tmp_path / "omni_moved.png")
        assert changed(scene_region(first), scene_region(moved)).sum() > 1000

        # a base joint inserted into a robot already shown: its frames hang from the base now
        version = upload(session, URDFS["testbot"], prefix="arm")
        assert page.wait_for_status(f"version {version}", timeout=60.0)
        root = Path("arm/links") / server.model.get("arm").root
        assert wait_for(lambda: root in viewer.nodes.nodes and viewer.nodes.pending == 0)
        assert viewer.nodes.nodes[root].parent is None
        before = wait_changed(page, moved, 500)
        base = OmniBaseJoint("arm/joints/base", Path("world"), root)
        client = ModelClient(session, "view")
        try:
            create, connect = f"create {base.name}", f"connect world {root}"
            version = client.submit(
                [
                    InsertAfter(f"create {root}", create, Create(base.name, base)),
                    InsertAfter(create, connect, Connect(base.name, base.parent, root)),
                ]
            )
        finally:
            client.close()
        assert page.wait_for_status(f"version {version}", timeout=60.0)
        ax, theta = km.Position("arm/joints/base/x"), km.Position("arm/joints/base/theta")
        assert wait_for(lambda: ax in viewer.panel.sliders and theta in viewer.panel.sliders)
        assert viewer.nodes.nodes[root].parent == Path("world")
        assert wait_for(lambda: viewer.nodes.pending == 0)
        move_slider(page, viewer, ax, "Home")  # to -2 m: the arm's gantry drives off
        gone = wait_changed(page, before, 1000)
        page.save(tmp_path / "inserted_moved.png")
        assert changed(scene_region(before), scene_region(gone)).sum() > 1000
        assert only_local(page) == []
    finally:
        page.close()


def test_a_recording_replays_with_a_time_slider_moved_in_the_page(browser, tmp_path):
    from kineverse.interop.mcap import McapRecorder
    from kineverse.viewer import ReplayViewer

    model = Model()
    load_urdf(model, URDFS["pr2"])
    torso = km.Position("pr2/joints/torso_lift_joint")
    path = tmp_path / "swing.mcap"
    with McapRecorder(path) as rec:
        rec.record_model(model, stamp=0.0)
        for k in range(31):
            rec.record(0.1 * k, {torso: 0.3 * k / 30})
    viewer = ReplayViewer(path, port=0)
    page = None
    try:
        page = open_page(browser, viewer)
        start = wait_drawn(page, 3000)
        page.page.get_by_role("slider").first.focus()
        page.page.keyboard.press("End")  # the time slider to the end of the recording
        assert wait_for(lambda: abs(viewer.time.value - viewer.duration) < 1e-9)
        end = wait_changed(page, start, 1500)
        page.save(tmp_path / "replay_end.png")
        assert changed(scene_region(start), scene_region(end)).sum() > 1500
        assert "t = 3.00 of 3.00 s" in page.status()
        assert only_local(page) == []
    finally:
        if page is not None:
            page.close()
        viewer.close()


def test_kineverse_view_prints_the_url_and_serves_the_bundled_client():
    import signal
    import subprocess
    import sys
    import threading
    import urllib.request

    cmd = [sys.executable, "-m", "kineverse", "view", str(URDFS["testbot"]), "--port", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        watchdog = threading.Timer(90, proc.kill)  # a silent process cannot block the test
        watchdog.start()
        line = ""
        while "viewer on http://127.0.0.1:" not in line:  # viser's banner comes first
            line = proc.stdout.readline()
            assert line, "kineverse view ended without printing its URL"
        watchdog.cancel()
        url = line.split("viewer on ")[1].split()[0]
        with urllib.request.urlopen(url, timeout=10) as response:
            assert b"<html" in response.read(2000).lower()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
