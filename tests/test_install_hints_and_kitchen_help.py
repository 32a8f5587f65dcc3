"""Docstrings name the PyPI project (kineverse-framework); ``demo kitchen
--unknown-object`` takes a shipped model's name (its help names it, not a checkout path)."""

from __future__ import annotations

import pytest

import kineverse.interop.mcap
import kineverse.sim
import kineverse.viewer
from kineverse import assets
from kineverse.cli._kitchen import unknown_file
from kineverse.errors import KineverseError


@pytest.mark.parametrize("module", [kineverse.viewer, kineverse.sim, kineverse.interop.mcap])
def test_install_hints_name_the_pypi_project(module):
    assert "pip install 'kineverse-framework[" in (module.__doc__ or "")
    assert "'kineverse[" not in (module.__doc__ or "")


def test_unknown_object_takes_a_shipped_name_or_a_path(capsys, tmp_path):
    from kineverse.cli import main

    assert unknown_file("cabinet") == str(assets.urdf("cabinet"))
    mine = tmp_path / "thing.urdf"
    assert unknown_file(str(mine)) == str(mine)  # paths pass through (read later)
    with pytest.raises(KineverseError, match="cabinet"):
        unknown_file("cupboard")  # the error lists the shipped models
    with pytest.raises(SystemExit):
        main(["demo", "kitchen", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "e.g. cabinet" in help_text and "src/kineverse/assets" not in help_text
