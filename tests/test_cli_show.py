"""`kineverse show`: readable formulas, JSON, numbers at a configuration, bounded output."""

from __future__ import annotations

import json

import numpy as np

from kineverse import assets
from kineverse.cli import main
from kineverse.kinematics import ForwardKinematics, load_urdf
from kineverse.model import Model
from test_cli_upload import server  # noqa: F401  (fixture)


def test_show_prints_formulas_json_and_numbers(server, capsys):  # noqa: F811
    flags, _ = server
    assert main(["upload", str(assets.urdf("testbot")), "--prefix", "bot", *flags]) == 0
    capsys.readouterr()
    path = "bot/links/gripper_link/pose"
    assert main(["show", path, *flags]) == 0
    text = capsys.readouterr().out
    assert "bot/joints/elbow_joint" in text and "__position" not in text  # km.pretty
    assert main(["show", path, "--q", "bot/joints/elbow_joint=0.5", "--json", *flags]) == 0
    shown = np.array(json.loads(capsys.readouterr().out))
    model = Model()
    bot = load_urdf(model, assets.urdf("testbot"), prefix="bot")
    fk = ForwardKinematics(model, bot, backend="casadi")
    expected = fk.poses(fk.vector({"elbow_joint": 0.5}))["gripper_link"]
    assert np.allclose(shown, expected, atol=1e-12)
    assert main(["show", "bot/links/gripper_link", "--json", "--depth", "0", *flags]) == 0
    shallow = json.loads(capsys.readouterr().out)
    assert shallow["type"] == "RigidBody" and shallow["pose"] == "…"
    assert main(["show", "bot/links/gripper_link", "--width", "20", *flags]) == 0
    assert "characters; --width to see more" in capsys.readouterr().out
    # a joint's limits are scalar expressions: numbers at a configuration, too
    joint = ["show", "bot/joints/elbow_joint", "--q", "bot/joints/elbow_joint=0.5", "--json"]
    assert main([*joint, *flags]) == 0
    limits = json.loads(capsys.readouterr().out)["constraints"]["position"]
    assert isinstance(limits["lower"], float) and isinstance(limits["expr"], float)
    assert limits["expr"] == 0.5
    assert main(["show", path, "--q", "nonsense", *flags]) == 1
    assert "--q expects DOF=VALUE" in capsys.readouterr().err
    # a joint's own name works like its path; a name the value ignores is said, not dropped
    assert main(["show", path, "--q", "elbow_joint=0.5", "--json", *flags]) == 0
    assert np.allclose(json.loads(capsys.readouterr().out), expected, atol=1e-12)
    assert main(["show", path, "--q", "elbo_joint=0.5", "--json", *flags]) == 0
    out = capsys.readouterr()
    assert "elbo_joint" in out.err and "bot/joints/elbow_joint" in out.err
    assert np.allclose(json.loads(out.out), fk.poses(fk.vector())["gripper_link"], atol=1e-12)
