import json
import subprocess
import sys
from importlib.metadata import entry_points

import pytest

from kineverse.cli import main


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for command in ("demo", "inspect", "fk", "serve", "upload", "list", "save", "load", "show"):
        assert command in text
    assert "publish-frames" in text


@pytest.mark.parametrize(
    "command",
    ["serve", "upload", "list", "save", "load", "show", "publish-frames", "secure-config"],
)
def test_every_network_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    assert "--world" in capsys.readouterr().out


def test_demo_diffdrive_writes_a_png_and_prints_json(tmp_path, capsys):
    out = tmp_path / "dd.png"
    assert main(["demo", "diffdrive", "--out", str(out), "--steps", "3"]) == 0
    assert out.exists()
    summary = json.loads(capsys.readouterr().out)
    assert summary["figure"] == str(out)


def test_unknown_subcommand_exits_with_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["frobnicate"])
    assert info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_console_script_points_at_main():
    scripts = {e.name: e.value for e in entry_points(group="console_scripts")}
    assert scripts["kineverse"] == "kineverse.cli:main"


def test_module_runs_as_a_program():
    result = subprocess.run(
        [sys.executable, "-m", "kineverse", "--version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout.startswith("kineverse ")


def test_inspect_reports_like_check_urdf(capsys):
    from robots import URDFS

    assert main(["inspect", str(URDFS["testbot"]), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["root"] == "base_link" and info["links"] == 10 and info["dof"] == 8
    assert info["joints_by_type"] == {"continuous": 2, "prismatic": 4, "revolute": 3}
    assert info["mimic"]["left_finger_joint"]["follows"] == "right_finger_joint"
    assert info["limits"]["elbow_joint"]["upper"] == 1.57
    assert main(["inspect", str(URDFS["pr2"])]) == 0
    text = capsys.readouterr().out
    assert "root link: base_footprint" in text and "DoF: 20" in text


def test_fk_prints_every_link_pose_as_json(capsys):
    import numpy as np

    from kineverse.kinematics import ForwardKinematics, load_urdf
    from kineverse.model import Model
    from robots import URDFS

    assert main(["fk", str(URDFS["microwave"]), "--q", "door_joint=0.5", "--json"]) == 0
    links = json.loads(capsys.readouterr().out)["links"]
    m = Model()
    path = load_urdf(m, URDFS["microwave"])
    fk = ForwardKinematics(m, path, backend="casadi")
    expected = fk.poses(fk.vector({"door_joint": 0.5}))
    assert set(links) == set(expected)
    for name, pose in expected.items():
        np.testing.assert_allclose(links[name], pose, atol=1e-12)


def test_fk_rejects_unknown_and_mimic_joints_with_a_helpful_message(capsys):
    from robots import URDFS

    assert main(["fk", str(URDFS["testbot"]), "--q", "nope=1"]) == 1
    assert "not a DoF" in capsys.readouterr().err
    assert main(["fk", str(URDFS["testbot"]), "--q", "left_finger_joint=0.01"]) == 1
    assert "mimic" in capsys.readouterr().err
    assert main(["fk", "/no/such.urdf"]) == 1
    assert "no such URDF file" in capsys.readouterr().err


def test_demo_lockbox_writes_the_plot(tmp_path, capsys):
    out = tmp_path / "lockbox.png"
    assert main(["demo", "lockbox", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert out.exists() and summary["reason"] == "goals met"
    assert len(summary["goals"]) == 6


def test_the_console_script_prints_library_warnings_as_one_line():
    from robots import URDFS

    code = (
        "import sys, warnings\nfrom kineverse.cli import main\n"
        f"sys.argv = ['kineverse', 'inspect', {str(URDFS['testbot'])!r}]\nmain()\n"
        "warnings.warn('something odd', RuntimeWarning)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert "kineverse: warning: something odd" in result.stderr
    assert "RuntimeWarning" not in result.stderr and "warnings.warn" not in result.stderr
