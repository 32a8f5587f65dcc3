"""``kineverse demo pushing`` on small settings: Fetch on its differential drive closes
one drawer; the JSON, the plots, the four frames and Table 4.4 are written."""

import json

import pytest

from kineverse.cli._main import main
from kineverse.demos import pushing
from kineverse.errors import KineverseError

PART = "sink_area_left_upper_drawer_handle"


def test_fetch_on_its_differential_drive_closes_a_drawer(tmp_path, capsys):
    status = main(
        [
            "demo",
            "pushing",
            "--robot",
            "fetch-diff",
            "--part",
            PART,
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    assert status == 0
    result = json.loads(capsys.readouterr().out)
    run = result["fetch-diff"][PART]
    assert set(run) >= {"closed", "iterations", "final_q", "iteration_ms"}
    assert run["closed"] and run["final_q"] < 0.02 and run["iterations"] <= 500
    for name in (f"fetch-diff_{PART}_plots.png", f"fetch-diff_{PART}_frames.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    table = (tmp_path / "table_4_4.md").read_text()
    assert "| fetch-diff | 14.3 ms | 0.77 ms |" in table and "1/1" in table


def test_unknown_robots_and_parts_are_named(tmp_path):
    with pytest.raises(KineverseError, match="unknown robot"):
        pushing.main("r2d2", out=tmp_path)
    with pytest.raises(KineverseError, match="unknown part"):
        pushing.main("pr2", part="door_to_narnia", out=tmp_path)
    with pytest.raises(SystemExit):
        main(["demo", "pushing", "--part", "door_to_narnia"])
