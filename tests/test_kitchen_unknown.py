"""The full chain of issue 18 item 5 in the running kitchen system: a cabinet loaded into
the simulator only is opened, learned from the observations, uploaded, tracked and
closed by the tidy-up behaviour (small setting: one cabinet, one opening, 1.5× real time)."""

from __future__ import annotations

import json

import pytest

from kineverse import assets
from kineverse.cli import main
from kineverse.demos._kitchen_unknown import unknown_object
from kineverse.errors import KineverseError
from kineverse.sim import Opening

CABINET = str(assets.urdf("cabinet"))


def test_the_unknown_object_defaults_to_its_first_drawer_and_names_bad_input(tmp_path, capsys):
    unknown = unknown_object(CABINET)
    assert unknown.opening.part == "cabinet/joints/drawer_joint"
    assert unknown.opening.q == pytest.approx(0.7 * 0.36)
    assert unknown.learned_dof == "cabinet/joints/drawer"  # the learner names joints by part
    with pytest.raises(KineverseError, match="no joint"):
        unknown_object(CABINET, opening=Opening("cabinet/joints/lid", 0.1, 1.0))
    code = main(["demo", "kitchen", "--unknown-object", CABINET, "--unknown-pose", "1,2",
                 "--out", str(tmp_path)])  # fmt: skip
    assert code != 0 and "is not X,Y,YAW" in capsys.readouterr().err


def test_a_cabinet_the_robot_does_not_know_is_learned_uploaded_and_closed(tmp_path):
    from kineverse.demos.kitchen import run

    unknown = unknown_object(CABINET, opening=Opening("cabinet/joints/drawer_joint", 0.15, 1.0))
    report = run(
        "pr2", noise=0.005, openings=[], unknown=unknown, duration=60.0, realtime_factor=1.5,
        record_interval=None, progress=False, out=tmp_path,
    )  # fmt: skip
    logs = {p.name: p.read_text()[-1500:] for p in tmp_path.glob("*.log")}
    found = report["unknown_object"]
    assert found["model_appeared_s"] is not None, json.dumps(logs)
    assert {e["child"]: e["family"] for e in found["learned"]}["drawer"] == "prismatic"
    assert found["closed"], json.dumps({"report": found, **logs})
    assert found["opened_at_s"] < found["model_appeared_s"] < found["closed_at_s"]
    assert report["closed"] == report["opened"] == 1 and report["false_triggers"] == 0
    assert all(code == 0 for code in report["exit_codes"].values()), report["exit_codes"]
    assert (tmp_path / "unknown.png").stat().st_size > 0
    saved = json.loads((tmp_path / "report.json").read_text())
    assert saved["unknown_object"]["closed_at_s"] == found["closed_at_s"]


def test_kineverse_learn_has_help(capsys):
    with pytest.raises(SystemExit):
        main(["learn", "--help"])
    assert "--shapes" in capsys.readouterr().out


def test_the_monitor_takes_the_dof_of_an_object_that_appears_later():
    from kineverse.apps import OpenMonitor

    monitor = OpenMonitor(["a"], hold=0.0)
    monitor.update(0.0, {"a": 0.3})
    monitor.update(0.1, {"a": 0.3})
    monitor.add(["a", "cabinet/joints/drawer"])  # a known DoF keeps its state
    assert monitor.open() == ["a"] and not monitor.is_open("cabinet/joints/drawer")
    monitor.update(0.2, {"cabinet/joints/drawer": 0.2})
    monitor.update(0.3, {"cabinet/joints/drawer": 0.2})
    assert monitor.open() == ["a", "cabinet/joints/drawer"]
