"""`kineverse load` composes worlds: operations the server already has (identical) are reused,
differing ones are refused by tag."""

from __future__ import annotations

import json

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
