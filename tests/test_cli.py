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
    assert "demo" in capsys.readouterr().out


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
        [sys.executable, "-m", "kineverse.cli._main", "--version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout.startswith("kineverse ")
