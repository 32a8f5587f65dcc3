"""`kineverse upload`: wheels read from the URDF, parents that exist, no silent clobbering."""

from __future__ import annotations

import warnings

import pytest

import kineverse.math as km
from kineverse import KineverseError, assets
from kineverse.cli import main
from kineverse.kinematics import DiffDriveJoint, find_wheels, load_urdf
from kineverse.model import Model
from kineverse.network import ModelClient, open_session
from test_network import free_endpoint
from test_network_processes import serve, stop


def _fetch() -> tuple[Model, object]:
    model = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return model, load_urdf(model, assets.urdf("fetch"), prefix="fetch")


def test_fetchs_wheels_radius_and_track_come_from_its_urdf():
    model, fetch = _fetch()
    wheels = find_wheels(model, fetch)
    assert (str(wheels.left), str(wheels.right)) == (
        "fetch/joints/l_wheel_joint",
        "fetch/joints/r_wheel_joint",
    )
    assert wheels.separation == pytest.approx(0.37476)  # published: 0.3748
    assert wheels.radius == pytest.approx(0.06, abs=5e-4)  # published: 0.06; mesh: 0.0603


def test_a_robot_without_wheels_says_which_flags_to_pass():
    model = Model()
    bot = load_urdf(model, assets.urdf("testbot"), prefix="bot")
    with pytest.raises(KineverseError, match="--wheel-radius and --wheel-separation"):
        find_wheels(model, bot)
    with pytest.raises(KineverseError, match="no revolute or continuous joint 'nope'"):
        find_wheels(model, bot, joints=("nope", "elbow_joint"))


def test_a_diff_drive_on_the_urdfs_wheel_joints_turns_them():
    base = DiffDriveJoint(
        "fetch/joints/base",
        "world",
        "fetch/links/base_link",
        wheel_joints=("fetch/joints/l_wheel_joint", "fetch/joints/r_wheel_joint"),
    )
    wl, wr = base.wheels
    assert wl is km.Velocity("fetch/joints/l_wheel_joint")
    x = base.coordinates()[0]
    assert wl in km.gradient(x) and wr in km.gradient(x)


@pytest.fixture
def server():
    endpoint = free_endpoint()
    proc = serve(endpoint, "up")
    try:
        assert "serving" in proc.stdout.readline()
        yield ["--world", "up", "--connect", endpoint, "--timeout", "20"], endpoint
    finally:
        stop(proc)


def test_upload_builds_the_diff_drive_from_the_urdf_and_composes_worlds(server, capsys):
    flags, endpoint = server
    fetch, bot = str(assets.urdf("fetch")), str(assets.urdf("testbot"))
    assert main(["upload", fetch, "--base", "diff-drive", *flags]) == 0
    assert "diff drive: wheel radius 0.0603 m, separation 0.3748 m" in capsys.readouterr().err
    # a second robot on the first one's base link
    parent = ["--parent", "fetch/links/base_link"]
    assert main(["upload", bot, "--prefix", "bot", "--base", "fixed", *parent, *flags]) == 0
    # the same prefix again is refused, a parent that does not exist too
    assert main(["upload", bot, "--prefix", "bot", *flags]) == 1
    assert "already has bot: upload under another name with --prefix" in capsys.readouterr().err
    assert main(["upload", bot, "--prefix", "b2", "--base", "omni", "--parent", "no", *flags]) == 1
    err = capsys.readouterr().err
    assert "--parent no: the server has no such frame" in err and "fetch/links/" in err
    session = open_session(connect=[endpoint])
    try:
        client = ModelClient(session, "up", timeout=20)
        joint = client.get("fetch/joints/base")
        assert isinstance(joint, DiffDriveJoint) and joint.wheel_speed == 17.4
        assert joint.wheel_joints == ("fetch/joints/l_wheel_joint", "fetch/joints/r_wheel_joint")
        assert str(client.get("bot/joints/base").parent) == "fetch/links/base_link"
        assert not client.has("b2")
        client.close()
    finally:
        session.close()


def test_package_directories_must_exist(server, capsys, tmp_path):
    flags, _ = server
    bot = str(assets.urdf("testbot"))
    assert main(["upload", bot, "--package", f"kineverse={tmp_path / 'nope'}", *flags]) == 1
    assert "is not a directory" in capsys.readouterr().err
    assert main(["inspect", bot, "--package", "kineverse=/nonexistent"]) == 1
    package = f"kineverse={assets.path('kineverse')}"
    assert main(["upload", bot, "--prefix", "pkg", "--package", package, *flags]) == 0


def test_base_options_the_chosen_base_ignores_are_refused_before_connecting(capsys):
    bot, nowhere = str(assets.urdf("testbot")), ["--connect", "tcp/127.0.0.1:1", "--timeout", "0.1"]
    assert main(["upload", bot, "--wheel-radius", "0.1", *nowhere]) == 1
    assert "--wheel-radius only applies with --base diff-drive" in capsys.readouterr().err
    assert main(["upload", bot, "--base", "fixed", "--linear-speed", "1", *nowhere]) == 1
    assert "--linear-speed only applies with --base omni" in capsys.readouterr().err
    assert main(["upload", bot, "--parent", "fetch/links/base_link", *nowhere]) == 1
    assert "--parent only applies with a --base joint" in capsys.readouterr().err


def test_serve_names_a_journal_it_cannot_open_and_a_malformed_endpoint(capsys):
    journal = ["serve", "--journal", "/nonexistent/dir/j.jsonl", "--listen", free_endpoint()]
    assert main(journal) == 1
    assert "cannot open the journal /nonexistent/dir/j.jsonl" in capsys.readouterr().err
    assert main(["serve", "--listen", "garbage"]) == 1
    err = capsys.readouterr().err
    assert "an endpoint looks like tcp/127.0.0.1:7447" in err and ".rs:" not in err
