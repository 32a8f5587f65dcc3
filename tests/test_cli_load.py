"""`kineverse load` composes worlds: operations the server already has (identical) are reused,
differing ones are refused by tag, and `--prefix` loads a renamed copy beside the first."""

from __future__ import annotations

import json

import numpy as np

import kineverse.math as km
from kineverse import assets
from kineverse.cli import main
from kineverse.kinematics import Frame, load_urdf
from kineverse.model import Create, Model, Set
from test_cli_upload import server  # noqa: F401  (fixture)


def test_a_saved_robot_loads_into_a_world_that_has_its_world_frame(server, capsys, tmp_path):  # noqa: F811
    flags, _ = server
    assert main(["upload", str(assets.urdf("microwave")), "--base", "fixed", *flags]) == 0
    saved = Model()
    saved.append("create world", Create("world", Frame()))
    load_urdf(saved, assets.urdf("testbot"), prefix="bot")
    file = tmp_path / "bot.json"
    file.write_text(json.dumps(saved.save()))
    capsys.readouterr()
    assert main(["load", str(file), *flags]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["reused"] == ["create world"]
    assert summary["operations"] == len(saved.tags) - 1
    assert main(["load", str(file), *flags]) == 0  # again: everything is there already
    assert json.loads(capsys.readouterr().out)["operations"] == 0
    other = Model()
    other.append("create world", Set("world", 5))
    clash = tmp_path / "clash.json"
    clash.write_text(json.dumps(other.save()))
    assert main(["load", str(clash), *flags]) == 1
    assert "already has an operation tagged 'create world' that differs" in (
        capsys.readouterr().err
    )


def test_two_copies_of_a_saved_robot_load_into_one_server_with_their_own_kinematics(
    server,  # noqa: F811
    capsys,
    tmp_path,
):
    flags, _ = server
    assert main(["upload", str(assets.urdf("fetch")), "--base", "diff-drive", *flags]) == 0
    file = tmp_path / "fetch.json"
    assert main(["save", str(file), *flags]) == 0
    capsys.readouterr()
    assert main(["load", str(file), "--prefix", "robot2", *flags]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["reused"] == ["create world"]
    assert main(["load", str(file), "--prefix", "robot2", *flags]) == 1
    assert "already has robot2: load under another --prefix" in capsys.readouterr().err
    assert main(["load", str(file), "--keep", "world", *flags]) == 1
    assert "--keep only applies with --prefix" in capsys.readouterr().err
    file2 = tmp_path / "both.json"
    assert main(["save", str(file2), *flags]) == 0
    world = Model.load(json.loads(file2.read_text()))
    original = Model.load(json.loads(file.read_text()))
    assert len(world.tags) == 2 * len(original.tags)  # + create robot2 − the shared world
    link = "fetch/links/gripper_link/pose"
    pose, first, second = original.get(link), world.get(link), world.get(f"robot2/{link}")
    symbols = sorted(km.free_symbols(pose), key=lambda s: s.name)
    renamed = [km.Symbol.of(f"robot2/{s.dof}", s.order) for s in symbols]
    assert km.free_symbols(first) == set(symbols) and km.free_symbols(second) == set(renamed)
    reference = km.compile(pose, symbols)
    both = km.compile(km.vstack([first, second]), [*symbols, *renamed])
    q1, q2 = np.random.default_rng(7).uniform(-1.0, 1.0, (2, len(symbols)))
    out = np.asarray(both(np.concatenate([q1, q2])))
    np.testing.assert_allclose(out[:4], reference(q1), atol=1e-12)
    np.testing.assert_allclose(out[4:], reference(q2), atol=1e-12)
    base = world.get("robot2/fetch/joints/base")
    assert base.wheel_joints == (
        "robot2/fetch/joints/l_wheel_joint",
        "robot2/fetch/joints/r_wheel_joint",
    )
