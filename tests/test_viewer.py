"""The viewer's server side without a browser: it follows model changes, reads each mesh
file once, limits its sliders, and fails with typed errors."""

from __future__ import annotations

import pathlib
import socket
import time

import numpy as np
import pytest

pytest.importorskip("viser")

import kineverse.math as km
from kineverse.cli import main
from kineverse.kinematics import Box, RigidBody, Shape, load_urdf
from kineverse.model import Create, Model
from kineverse.viewer import Viewer, slider_range
from robots import URDFS
from test_network import wait_for


def test_a_model_change_adds_and_removes_frames_and_reuses_the_meshes():
    model = Model()
    load_urdf(model, URDFS["pr2"])
    with Viewer(model, port=0) as viewer:
        assert wait_for(lambda: viewer.rebuilds == 1 and viewer.updates >= 1)
        assert wait_for(lambda: viewer.nodes.pending == 0)  # meshes come after the frames
        frames, files = len(viewer.nodes.nodes), viewer.assets.files_read
        assert files + viewer.assets.disk_hits > 10
        assert len(viewer.panel.sliders) == len(viewer.poses.symbols)
        box = RigidBody(visuals=(Shape(Box((0.2, 0.2, 0.2))),))
        model.append("marker", Create("marker", box))
        model.dispatch_events()
        assert wait_for(lambda: viewer.rebuilds == 2 and len(viewer.nodes.nodes) == frames + 1)
        assert wait_for(lambda: viewer.nodes.pending == 0)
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


def shown_world_poses(nodes):
    """T_root_frame of every node as the browser composes it: the node's pose relative
    to its parent node, times the parent's."""
    import viser.transforms as vtf

    out = {}
    for path, node in nodes.nodes.items():  # parents first
        T = np.eye(4)
        T[:3, :3] = vtf.SO3(np.asarray(node.root.wxyz)).as_matrix()
        T[:3, 3] = node.root.position
        out[path] = out[node.parent] @ T if node.parent is not None else T
    return out


def test_nodes_hang_from_their_parent_frames_and_a_base_joint_inserted_later_reparents():
    from kineverse.kinematics import Frame, FramePoses, OmniBaseJoint, insert_joint
    from kineverse.model import Path

    model = Model()
    model.append("create world", Create("world", Frame()))
    load_urdf(model, URDFS["testbot"], prefix="bot")
    with Viewer(model, port=0) as viewer:
        assert wait_for(lambda: viewer.updates >= 1 and viewer.nodes.pending == 0)
        root = Path("bot/links") / model.get("bot").root
        assert viewer.nodes.nodes[root].parent is None
        elbow = km.Position("bot/joints/elbow_joint")
        viewer.set_values({elbow: 0.7})
        assert wait_for(lambda: viewer.values.get(elbow) == 0.7 and not viewer._values_dirty)
        time.sleep(0.1)
        expected = FramePoses(model)({elbow: 0.7})
        shown = shown_world_poses(viewer.nodes)
        assert max(np.abs(shown[p] - expected[p]).max() for p in expected) < 1e-9
        # only the frames right below the elbow get new poses when it moves
        viewer._stop.set()  # the test drives the scene from here on
        viewer._thread.join()
        with viewer.server.atomic():
            moved = viewer.nodes.set_poses(FramePoses(model)({elbow: 0.2}))
        below = [p for p, f in viewer.nodes.nodes.items() if f.frame.parent is not None]
        assert 1 <= moved < len(below)

        base = OmniBaseJoint("bot/joints/base", Path("world"), root)
        insert_joint(model, base.name, base, after=f"create {root}")
        model.dispatch_events()
        viewer._model_dirty = True
        viewer.refresh()
        viewer.nodes.add_pending()
        x, theta = km.Position("bot/joints/base/x"), km.Position("bot/joints/base/theta")
        assert x in viewer.panel.sliders and theta in viewer.panel.sliders
        assert viewer.nodes.nodes[root].parent == Path("world")
        values = {x: 0.5, theta: 1.0, elbow: 0.3}
        viewer.set_values(values)
        viewer.refresh()
        expected = FramePoses(model)(values)
        shown = shown_world_poses(viewer.nodes)
        assert set(shown) == set(expected)
        assert max(np.abs(shown[p] - expected[p]).max() for p in expected) < 1e-9
        visuals = [n for n in viewer.nodes.nodes.values() if n.visuals]
        assert visuals and all(h.name.startswith(n.name + "/") for n in visuals for h in n.visuals)
        assert viewer.nodes.nodes[root].name.startswith(viewer.nodes.nodes[Path("world")].name)


def test_converted_meshes_are_kept_on_disk_by_content_and_read_back(tmp_path):
    from kineverse.kinematics import FramePoses, Mesh
    from kineverse.viewer import AssetCache

    model = Model()
    load_urdf(model, URDFS["panda"])  # Collada meshes: the slow ones to convert
    shapes = [s for f in FramePoses(model).frames.values() for s in getattr(f, "visuals", ())]
    meshes = [s.geometry for s in shapes if isinstance(s.geometry, Mesh)]
    first = AssetCache(tmp_path)
    documents = [first.glb(g) for g in meshes]
    assert first.files_read == len({g.filename for g in meshes}) and first.disk_hits == 0
    assert all(d[:4] == b"glTF" for d in documents)
    again = AssetCache(tmp_path)
    assert [again.glb(g) for g in meshes] == documents
    assert again.files_read == 0 and again.disk_hits == len(set(documents))
    scaled = Mesh(meshes[0].filename, scale=(2.0, 2.0, 2.0))
    assert again.glb(scaled) != documents[0] and again.files_read == 1  # another entry
    copy = tmp_path / "copy" / "link0.dae"
    copy.parent.mkdir()
    copy.write_bytes(pathlib.Path(meshes[0].filename).read_bytes() + b"\n")
    assert AssetCache(tmp_path).glb(Mesh(str(copy))) is not None  # changed bytes: converted
    assert not AssetCache(disk=False).directory


def glb_faces(document):
    import io

    import trimesh

    scene = trimesh.load(io.BytesIO(document), file_type="glb", process=False)
    return sum(len(g.faces) for g in scene.geometry.values()), scene.bounds


def test_large_meshes_are_simplified_for_display_and_rigid_groups_merged(tmp_path):
    from kineverse.kinematics import Mesh
    from kineverse.viewer import AssetCache

    base = URDFS["pr2"].parents[1] / "meshes" / "base_v0" / "base.stl"
    mesh = Mesh(str(base))
    full = AssetCache(tmp_path, full=True)
    n_full, _ = glb_faces(full.glb(mesh))
    n_small, _ = glb_faces(AssetCache(tmp_path, faces=300).glb(mesh))
    assert n_full > 1000 and 200 <= n_small <= 330  # quadric decimation to about 300
    # two shapes, the second 1 m along x, in one mesh with both shapes' triangles
    shift = np.eye(4)
    shift[0, 3] = 1.0
    box = Box((0.2, 0.2, 0.2))
    merged, alone = full.merged_glb([(mesh, np.eye(4)), (box, shift)])
    faces, bounds = glb_faces(merged)
    assert alone == [] and faces == n_full + 12 and bounds[1][0] == pytest.approx(1.1)
    again = AssetCache(tmp_path, full=True)  # a later start reads no mesh file
    assert again.merged_glb([(mesh, np.eye(4)), (box, shift)]) == (merged, [])
    assert again.files_read == 0


def test_frames_fixed_to_a_moving_frame_share_its_mesh_and_follow_changes():
    from kineverse.model import Append, Path, Set

    model = Model()
    load_urdf(model, URDFS["pr2"])
    with Viewer(model, port=0) as viewer:
        assert wait_for(lambda: viewer.updates >= 1 and viewer.nodes.pending == 0)
        nodes = viewer.nodes.nodes
        shapes = sum(len(getattr(n.frame, "visuals", ())) for n in nodes.values())
        handles = sum(len(n.visuals or ()) for n in nodes.values())
        assert handles < shapes / 2  # PR2: 64 visual shapes
        for members in viewer.nodes.groups.values():
            assert all(nodes[p].visuals == [] for p in members[1:])
    # a fixed frame moves (a constant changed): its group's mesh is made again
    box = (Shape(Box((0.1, 0.1, 0.1))),)
    T = km.translation(0.5, 0, 0)
    model = Model()
    model.append("a", Create("a", RigidBody(visuals=box)))
    model.append(
        "b", Create("b", RigidBody(parent=Path("a"), T_parent_frame=T, pose=T, visuals=box))
    )
    with Viewer(model, port=0) as viewer:
        nodes = viewer.nodes.nodes
        a = Path("a")
        assert wait_for(lambda: a in nodes and nodes[a].visuals and not viewer.nodes.pending)
        old = nodes[Path("a")].visuals
        assert len(old) == 1 and nodes[Path("b")].visuals == []
        T = km.translation(0.8, 0, 0)
        model.change(
            [
                Append(
                    "move b",
                    Set("b", RigidBody(parent=Path("a"), T_parent_frame=T, pose=T, visuals=box)),
                )
            ]
        )
        model.dispatch_events()
        assert wait_for(
            lambda: nodes[Path("a")].visuals not in (None, old) and not viewer.nodes.pending
        )
        assert viewer.nodes.world_pose(Path("b"))[0, 3] == pytest.approx(0.8)
