"""An empty robot (no links, e.g. a macro-only xacro) is a UrdfError, not a robot with
root "" (check_urdf refuses it too); errors of a URDF file name the file; loading one
URDF twice says to pass prefix=."""

from __future__ import annotations

import pytest

from kineverse.errors import HistoryError, UrdfError
from kineverse.kinematics import load_urdf, parse_urdf
from kineverse.model import Model
from robots import URDFS


def test_an_empty_robot_is_an_error(tmp_path):
    with pytest.raises(UrdfError, match="defines no links") as caught:
        parse_urdf('<robot name="x"/>')
    assert caught.value.element == "robot"
    empty = tmp_path / "empty.urdf"
    empty.write_text('<robot name="x"/>')
    with pytest.raises(UrdfError, match=r"empty\.urdf: robot 'x' defines no links"):
        load_urdf(Model(), empty)


def test_a_macro_only_xacro_says_it_may_only_define_macros(tmp_path):
    pytest.importorskip("xacrodoc")
    macros = tmp_path / "macros.xacro"
    macros.write_text(
        '<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="m">'
        '<xacro:macro name="arm" params="prefix"><link name="${prefix}base"/></xacro:macro>'
        "</robot>"
    )
    with pytest.raises(UrdfError, match=r"macros\.xacro: .*no links.*only macros"):
        load_urdf(Model(), macros)


def test_a_malformed_file_is_named(tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text('<robot name="x"><link name="a"></robot>')
    with pytest.raises(UrdfError, match=r"broken\.urdf: not well-formed XML"):
        load_urdf(Model(), bad)


def test_loading_a_urdf_twice_hints_at_the_prefix():
    model = Model()
    load_urdf(model, URDFS["ur5"])
    with pytest.raises(HistoryError, match="prefix="):
        load_urdf(model, URDFS["ur5"])
    load_urdf(model, URDFS["ur5"], prefix="second")  # the fix it names


def test_model_load_of_a_file_name_says_to_parse_it_first(tmp_path):
    from kineverse.errors import SerializationError
    from kineverse.model import read_json

    model = Model()
    load_urdf(model, URDFS["ur5"])
    saved = tmp_path / "ur5.json"
    saved.write_text(__import__("json").dumps(model.save()))
    with pytest.raises(SerializationError, match=r"read_json\(Path\(file\)"):
        Model.load(str(saved))
    assert Model.load(read_json(saved.read_bytes())).has("ur5")  # the way it names


def test_the_command_line_names_a_malformed_file_once(tmp_path, capsys):
    from kineverse.cli import main

    bad = tmp_path / "broken.urdf"
    bad.write_text('{"format": "x"}')
    assert main(["inspect", str(bad)]) != 0
    err = capsys.readouterr().err
    assert err.count(str(bad)) == 1 and "not well-formed XML" in err
