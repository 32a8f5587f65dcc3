"""The live viewer and the replay serve their page before they read what they show; the
live viewer's mirror confines received meshes to its packages (``--package``); meshes
come after the frames. Real Zenoh sessions on 127.0.0.1, real viser servers."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
import urllib.request
import warnings

import numpy as np
import pytest

pytest.importorskip("viser")

from kineverse import assets
from kineverse.errors import KineverseError
from kineverse.kinematics import Mesh, RigidBody, Shape, load_urdf
from kineverse.model import Append, Create, Model
from kineverse.network import OperationsClient
from kineverse.viewer import LiveViewer, ReplayViewer
from robots import URDFS
from test_network import net, wait_for  # noqa: F401 - the fixture

pytestmark = pytest.mark.filterwarnings("ignore:.*the mesh is dropped:RuntimeWarning")

OURS = "package://viewer_test_pkg/robot.stl"  # only this test's --package knows it
HOSTILE = "/etc/passwd"


def served(url: str) -> bool:
    with urllib.request.urlopen(url, timeout=10) as answer:
        return answer.status == 200 and b"<html" in answer.read(2000).lower()


def upload(session, package_dir) -> None:
    """A body whose meshes claim files on the sender's machine: one of ours, one hostile."""
    stl = assets.path("kineverse") / "meshes" / "suzanne.stl"
    shutil.copy(stl, package_dir / "robot.stl")
    shapes = tuple(
        Shape(Mesh(f"/home/remote/{i}.stl", (1.0, 1.0, 1.0), uri), np.eye(4))
        for i, uri in enumerate((OURS, HOSTILE))
    )
    writer = OperationsClient(session, "test")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        writer.submit([Append("create thing", Create("thing", RigidBody(visuals=shapes)))])
    writer.close()


def test_the_live_viewer_serves_first_and_draws_only_meshes_inside_its_packages(
    net,  # noqa: F811
    tmp_path,
):
    _, _, session, _, _ = net
    seen = []
    with pytest.raises(KineverseError):  # no server for this world: served, then timed out
        LiveViewer(session, "nowhere", port=0, timeout=1.0, on_serving=lambda u: seen.append(u))
    assert len(seen) == 1 and seen[0].startswith("http://127.0.0.1:")
    upload(session, tmp_path)
    with pytest.warns(RuntimeWarning, match="passwd"):
        viewer = LiveViewer(
            session,
            "test",
            port=0,
            packages={"viewer_test_pkg": tmp_path},
            on_serving=lambda url: seen.append(served(url)),
        )
    try:
        assert seen[1:] == [True]
        shapes = viewer.mirror.model.get("thing").visuals
        assert [s.geometry.filename for s in shapes] == [str(tmp_path / "robot.stl"), ""]
        assert any(HOSTILE in r for r in viewer.mirror.meshes.refused)
        drawn = lambda: [n.visuals for n in viewer.nodes.nodes.values() if n.visuals]  # noqa: E731
        assert wait_for(lambda: viewer.nodes.pending == 0 and drawn(), 30)
        assert len(drawn()) == 1 and len(drawn()[0]) == 1  # ours drawn, the dropped one not
        assert viewer.assets.files_read == 1
    finally:
        viewer.close()
    with warnings.catch_warnings():  # without the package, ours is dropped too
        warnings.simplefilter("ignore", RuntimeWarning)
        bare = LiveViewer(session, "test", port=0)
    try:
        assert [s.geometry.filename for s in bare.mirror.model.get("thing").visuals] == ["", ""]
    finally:
        bare.close()


def test_kineverse_view_world_passes_package_to_its_mirror(net, tmp_path):  # noqa: F811
    _, _, session, endpoint, _ = net
    upload(session, tmp_path)

    def stderr_of(*extra):
        cmd = [sys.executable, "-m", "kineverse", "view", "--world", "test", "--port", "0"]
        cmd += ["--connect", endpoint, *extra]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            lines = []
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:  # the hostile mesh's warning: fetched
                line = proc.stderr.readline()
                lines.append(line)
                if HOSTILE in line or not line:
                    break
            return "".join(lines)
        finally:
            proc.terminate()
            proc.wait(timeout=30)

    with_package = stderr_of("--package", f"viewer_test_pkg={tmp_path}")
    assert HOSTILE in with_package and "viewer_test_pkg" not in with_package
    assert "viewer_test_pkg" in stderr_of()


def test_a_replay_serves_before_reading_and_streams_its_meshes_after_the_frames(tmp_path):
    from kineverse.interop.mcap import write_recording
    from kineverse.kinematics import FramePoses

    model = Model()
    load_urdf(model, URDFS["pr2"])
    symbols = FramePoses(model).symbols
    path = tmp_path / "run.mcap"
    write_recording(path, model, ((0.1 * k, {s: 0.01 * k for s in symbols}) for k in range(5)))
    seen = []
    viewer = ReplayViewer(path, port=0, on_serving=lambda url: seen.append(served(url)))
    try:
        assert seen == [True] and viewer.updates == 1
        assert viewer.nodes.bounds() is not None  # the frames are placed before any mesh
        assert wait_for(lambda: viewer.nodes.pending == 0, 60)
        shapes = sum(len(getattr(f.frame, "visuals", ())) for f in viewer.nodes.nodes.values())
        handles = sum(len(n.visuals or ()) for n in viewer.nodes.nodes.values())
        assert 0 < handles < shapes / 2  # rigid groups: one mesh each
    finally:
        viewer.close()
