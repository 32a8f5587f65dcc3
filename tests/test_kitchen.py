"""The full kitchen system: the open monitor's decisions under noise, and one short
scenario end to end — server, simulator, tracker and tidy-up behaviour as separate
processes, a drawer opened at α = 0.01, the tracker, the server and the behaviour killed
and restarted during the push — that must end with the drawer closed and no false
trigger."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kineverse.apps import OpenMonitor
from kineverse.cli import main
from kineverse.demos._kitchen_run import Fault, parse_fault
from kineverse.errors import KineverseError
from kineverse.sim import Opening

DRAWER = "iai_kitchen/joints/sink_area_left_upper_drawer_main_joint"


def test_noise_within_the_trackers_uncertainty_never_opens_a_part():
    monitor = OpenMonitor(["a", "b"], open_above=0.05, confidence=2.0, hold=0.3)
    rng = np.random.default_rng(0)
    for k in range(3000):  # 100 s at 30 Hz: estimates jitter by σ = 0.03 around 0
        q = rng.normal(0.0, 0.03, 2)
        assert monitor.update(k / 30, {"a": q[0], "b": q[1]}, {"a": 0.03, "b": 0.03}) == []
    assert monitor.open() == []


def test_an_opened_part_opens_after_the_hold_time_and_closes_below_the_threshold():
    monitor = OpenMonitor(
        ["a"], open_above=0.05, closed_below=0.02, confidence=2.0, hold=0.3, smoothing=0
    )
    assert monitor.update(0.0, {"a": 0.3}, {"a": 0.01}) == []
    assert monitor.update(0.2, {"a": 0.3}, {"a": 0.01}) == []
    assert monitor.update(0.31, {"a": 0.3}, {"a": 0.01}) == ["a"] and monitor.is_open("a")
    monitor.update(1.0, {"a": 0.04}, {"a": 0.01})  # between the thresholds: still open
    assert monitor.update(2.0, {"a": 0.04}, {"a": 0.01}) == [] and monitor.is_open("a")
    monitor.update(3.0, {"a": 0.01}, {"a": 0.01})
    assert monitor.update(3.4, {"a": 0.01}, {"a": 0.01}) == ["a"] and not monitor.is_open("a")
    # an uncertain estimate does not open a part, however large it is
    assert monitor.update(4.0, {"a": 0.3}, {"a": 1e6}) == []
    assert monitor.update(5.0, {"a": 0.3}, {"a": 1e6}) == []


def test_one_low_estimate_among_noisy_ones_does_not_end_a_push():
    monitor = OpenMonitor(["a"], closed_below=0.01, hold=0.3, smoothing=0.5)
    monitor.update(0.0, {"a": 0.3})
    monitor.update(0.4, {"a": 0.3})
    assert monitor.is_open("a")
    rng = np.random.default_rng(1)
    for k in range(300):  # 10 s at 30 Hz: the part at 0.03, estimates ±0.02, some below 0.01
        monitor.update(1.0 + k / 30, {"a": 0.03 + rng.normal(0.0, 0.02)})
    assert monitor.is_open("a")
    for k in range(60):  # really closed: the average goes below 0.01 and the push ends
        monitor.update(12.0 + k / 30, {"a": 0.0 + rng.normal(0.0, 0.01)})
    assert not monitor.is_open("a")


def test_faults_parse_and_fail_with_typed_errors():
    assert parse_fault("tidy@12.5") == Fault("tidy", 12.5)
    for bad in ("sim@3", "tidy", "tidy@x", "tidy@-1"):
        with pytest.raises(KineverseError):
            parse_fault(bad)


@pytest.mark.parametrize("command", [["track"], ["tidy"], ["demo", "kitchen"]])
def test_the_system_commands_have_help(command, capsys):
    with pytest.raises(SystemExit):
        main([*command, "--help"])
    assert "usage" in capsys.readouterr().out


def test_the_kitchen_system_closes_a_drawer_through_process_faults(tmp_path):
    from kineverse.demos.kitchen import run

    report = run(
        "pr2",
        noise=0.01,
        openings=[Opening(DRAWER, 0.3, 2.0)],
        duration=55.0,
        realtime_factor=1.5,
        faults=[Fault("tracker", 4.0), Fault("server", 6.0), Fault("tidy", 8.0)],
        record_interval=None,
        progress=False,
        out=tmp_path,
    )  # every process is ended by run(), also when it fails
    logs = {p.name: p.read_text()[-1500:] for p in tmp_path.glob("*.log")}
    assert report["closed"] == report["opened"] == 1, json.dumps(logs)
    assert report["false_triggers"] == 0
    assert report["restarts"] == {"tracker": 1, "server": 1, "tidy": 1}
    assert all(code == 0 for code in report["exit_codes"].values()), report["exit_codes"]
    assert report["tracking_error"]["mean"] < 0.01
    assert (tmp_path / "kitchen.png").stat().st_size > 0
    saved = json.loads((tmp_path / "report.json").read_text())
    assert saved["parts"][0]["closed"] and saved["parts"][0]["time_to_close_s"] > 0


def test_the_command_line_knows_the_same_robots_as_the_scenario():
    from kineverse.apps import ROBOTS
    from kineverse.cli._kitchen import ROBOTS as CLI_ROBOTS

    assert CLI_ROBOTS == ROBOTS


def test_apps_import_no_demos_and_the_pushing_demo_needs_no_simulator():
    import pathlib
    import re
    import subprocess
    import sys

    apps = pathlib.Path(__file__).resolve().parents[1] / "src" / "kineverse" / "apps"
    for path in apps.glob("*.py"):
        assert not re.search(r"from \.\.demos|kineverse\.demos", path.read_text()), path
    code = (
        "import sys, kineverse.demos.pushing, kineverse.apps; "
        "sys.exit(1 if 'kineverse.sim' in sys.modules else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_the_pr2_model_comes_from_example_robot_data():
    from kineverse import assets

    assert assets.urdf("pr2").name == "pr2.urdf" and assets.urdf("pr2").is_file()
    with pytest.raises(KineverseError, match="pr2"):
        assets.urdf("pr3")
