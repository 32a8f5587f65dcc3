"""Mirrors confine the meshes of received models (issue 17, item 9): a remote model cannot
make a mirror — nor a collision scene built on it — read a file outside this machine's
package roots. Real Zenoh sessions on 127.0.0.1."""

import warnings

import numpy as np
import pytest

import audit
from kineverse import assets
from kineverse.geometry import CollisionScene
from kineverse.kinematics import Box, Mesh, RigidBody, Shape
from kineverse.model import Append, Create, Path
from kineverse.network import ModelClient, OperationsClient
from test_network import net, wait_for  # noqa: F401 - the fixture

#: the writers' own mirrors drop the bad meshes too (and warn): expected here
pytestmark = pytest.mark.filterwarnings("ignore:.*the mesh is dropped:RuntimeWarning")

GOOD = "package://kineverse/meshes/suzanne.stl"
BAD = [
    "/etc/passwd",
    "file:///etc/shadow",
    "package:///etc/passwd",
    "package://kineverse/../../../../../../etc/passwd",
    "../../../../../../etc/passwd",
    "package://no_such_package_here/m.stl",
]


def body(uris, filename="/home/remote/robot/meshes/m.stl"):
    """A link whose collision meshes claim ``filename`` on the sender's machine."""
    shapes = tuple(Shape(Mesh(filename, (1.0, 1.0, 1.0), uri), np.eye(4)) for uri in uris)
    return RigidBody(collisions=shapes, visuals=(Shape(Box((0.1, 0.1, 0.1))),))


def filenames(value):
    return [s.geometry.filename for s in value.collisions]


def test_mirrors_resolve_received_meshes_inside_the_local_package_roots(net):  # noqa: F811
    server, _, cs, _, _ = net
    writer = OperationsClient(cs, "test")
    writer.submit([Append("create robot", Create("robot", {}))])
    writer.submit([Append("create robot/a", Create("robot/a", body([GOOD, *BAD])))])
    writer.submit([Append("create robot/good", Create("robot/good", body([GOOD])))])
    local = str(assets.path("kineverse") / "meshes" / "suzanne.stl")
    with pytest.warns(RuntimeWarning, match="outside|unknown here"):
        ops = OperationsClient(cs, "test")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        data = ModelClient(cs, "test", root="robot")
    # the history (ops mirror) and the snapshot (data mirror): the remote claim is gone
    assert filenames(ops.model.get("robot/a")) == [local] + [""] * len(BAD)
    assert filenames(data.get("robot/a")) == [local] + [""] * len(BAD)
    assert len(ops.meshes.refused) == len(BAD) and "/etc/passwd" in ops.meshes.refused[0]
    # published updates pass through the guard too
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        writer.submit([Append("create robot/b", Create("robot/b", body(["/etc/hostname"])))])
        assert wait_for(lambda: ops.model.has("robot/b") and data.has("robot/b"))
    assert filenames(ops.model.get("robot/b")) == [""]
    assert filenames(data.get("robot/b")) == [""]
    # the server keeps what was sent (it reads no mesh): only mirrors re-resolve
    assert filenames(server.model.get("robot/b")) == ["/home/remote/robot/meshes/m.stl"]
    # a collision scene on the mirror loads the good mesh and opens nothing it names
    audit.watch.update(on=True, no_open=True, seen=[])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            scene = CollisionScene(ops.model, "robot", on_error="warn", backend="casadi")
    finally:
        audit.watch["on"] = False
    opened = [str(p) for event, p in audit.watch["seen"] if event == "open"]
    assert not [p for p in opened if "passwd" in p or "shadow" in p or "hostname" in p]
    assert Path("robot/good") in scene.bodies  # the confined mesh loads
    assert set(scene.errors) == {Path("robot/a"), Path("robot/b")}  # dropped ones: missing
    for client in (ops, data, writer):
        client.close()


def test_a_mirror_finds_meshes_in_the_packages_it_is_given(net, tmp_path):  # noqa: F811
    _, _, cs, _, _ = net
    package = tmp_path / "my_robot"
    (package / "meshes").mkdir(parents=True)
    (package / "meshes" / "part.stl").write_bytes(
        (assets.path("kineverse") / "meshes" / "suzanne.stl").read_bytes()
    )
    writer = OperationsClient(cs, "test")
    uri = "package://my_robot/meshes/part.stl"
    writer.submit([Append("create part", Create("part", body([uri])))])
    with pytest.warns(RuntimeWarning, match="unknown here"):
        blind = OperationsClient(cs, "test")
    assert filenames(blind.model.get("part")) == [""]
    assert "package://my_robot" in blind.meshes.refused[-1]
    seeing = OperationsClient(cs, "test", packages={"my_robot": package})
    assert filenames(seeing.model.get("part")) == [str((package / "meshes/part.stl").resolve())]
    assert not seeing.meshes.refused
    assert Path("part") in {Path(p) for p in seeing.model.paths(depth=1)}
    for client in (blind, seeing, writer):
        client.close()


BOT = """<robot name="bot"><link name="base_link"><collision><geometry>
  <mesh filename="package://integ_pkg/meshes/part.stl"/></geometry></collision></link></robot>"""


def served_bot(tmp_path, writer):
    """``bot`` (its collision mesh in package integ_pkg at ``tmp_path``) on the server."""
    from kineverse.kinematics import Frame, load_urdf
    from kineverse.model import Model

    meshes = tmp_path / "integ_pkg" / "meshes"
    meshes.mkdir(parents=True)
    (meshes / "part.stl").write_bytes(
        (assets.path("kineverse") / "meshes/suzanne.stl").read_bytes()
    )
    model = Model()
    model.append("create world", Create("world", Frame()))
    load_urdf(model, BOT, packages={"integ_pkg": str(tmp_path / "integ_pkg")})
    writer.submit([Append(t, op) for t, op in model.operations])
    return str(meshes / "part.stl")


def test_the_simulator_mirror_finds_meshes_in_the_packages_it_is_given(served_world, tmp_path):
    pytest.importorskip("mujoco")
    from kineverse.sim import SimulatorNode

    session, writer = served_world
    local = served_bot(tmp_path, writer)
    node = SimulatorNode(session, "test", robot="bot", camera="base_link", realtime_factor=0.0,
                         packages={"integ_pkg": str(tmp_path / "integ_pkg")})  # fmt: skip
    try:
        assert node.mirror.meshes.refused == []
        assert filenames(node.mirror.model.get("bot/links/base_link")) == [local]
        assert node.sim.scene.assets and not node.sim.scene.skipped_meshes  # in MuJoCo
    finally:
        node.close()
    with pytest.warns(RuntimeWarning, match="unknown here"):  # no --package: not found
        node = SimulatorNode(session, "test", robot="bot", camera="base_link", realtime_factor=0.0)
    try:
        assert len(node.mirror.meshes.refused) == 1
        assert filenames(node.mirror.model.get("bot/links/base_link")) == [""]
    finally:
        node.close()


def test_kineverse_sim_passes_package_to_its_mirror(tmp_path):
    """The command line: ``kineverse sim --package NAME=DIR`` (real processes)."""
    pytest.importorskip("mujoco")
    import subprocess
    import sys

    from kineverse.network import free_endpoint, open_session
    from test_network_processes import serve, stop

    endpoint = free_endpoint()
    server = serve(endpoint, "simpkg")
    session = open_session(connect=[endpoint])
    try:
        assert "serving" in server.stdout.readline()
        writer = OperationsClient(session, "simpkg", timeout=20.0)
        served_bot(tmp_path, writer)
        command = [sys.executable, "-m", "kineverse", "sim", "--world", "simpkg",
                   "--connect", endpoint, "--robot", "bot", "--camera", "base_link",
                   "--duration", "0.1", "--realtime-factor", "0"]  # fmt: skip
        runs = {}
        for extra in ([], ["--package", f"integ_pkg={tmp_path / 'integ_pkg'}"]):
            runs[bool(extra)] = subprocess.run(
                command + extra, capture_output=True, text=True, timeout=120
            )
        for run in runs.values():
            assert run.returncode == 0, run.stderr
        assert "integ_pkg" in runs[False].stderr and "unknown here" in runs[False].stderr
        assert "unknown here" not in runs[True].stderr and "dropped" not in runs[True].stderr
        bad = subprocess.run([*command, "--package", "integ_pkg=/no/such/dir"],
                             capture_output=True, text=True, timeout=120)  # fmt: skip
        assert bad.returncode != 0 and "not a directory" in bad.stderr
        assert "Traceback" not in bad.stderr
        writer.close()
    finally:
        session.close()
        stop(server)
