"""`kineverse demo estimation`: the ground truth is right, the scoring measures what it
says, and a tiny run writes the table and the plots (the full run is the demo's and the
benchmark's job)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kineverse.cli import main as cli
from kineverse.demos import estimation
from kineverse.demos._estimation_eval import BASELINE, FULL, Level, run_scene
from kineverse.demos._estimation_mechanisms import crank_slider, screw
from kineverse.demos._estimation_scenes import arm, kitchen_subtrees
from kineverse.estimation import relative_poses


def consistent(scene):
    """Worst deviation of the truth from the clean poses: the axis turns with neither
    part, the point on it stays put (up to the screw's advance along the axis)."""
    worst = 0.0
    for r in scene.truth.values():
        if r.family not in ("revolute", "screw", "prismatic"):
            continue
        T = relative_poses(scene.poses[r.a], scene.poses[r.b])
        worst = max(worst, np.abs(np.einsum("nij,j->ni", T[:, :3, :3], r.axis_b) - r.axis_a).max())
        if r.point_b is not None:
            d = np.einsum("nij,j->ni", T[:, :3, :3], r.point_b) + T[:, :3, 3] - r.point_a
            if r.family == "screw":
                along = d @ r.axis_a
                assert np.allclose(along, r.pitch * (r.values - r.values[0]))
                d = d - np.outer(along, r.axis_a)
            worst = max(worst, np.abs(d).max())
    return worst


@pytest.fixture(scope="module")
def kitchen():
    return kitchen_subtrees(8)


def test_the_kitchen_sub_trees_hold_its_23_joints_with_a_consistent_truth(kitchen):
    joints = [r for s in kitchen for r in s.joints]
    assert len(joints) == 23
    assert sorted({r.family for r in joints}) == ["prismatic", "revolute"]
    assert sum(r.family == "prismatic" for r in joints) == 15
    for scene in [*kitchen, screw(8), crank_slider(8), arm("ur5", 8)]:
        assert consistent(scene) < 1e-9, scene.name
    # the island's drawers are two moving DoF apart from each other, not one joint
    island = next(s for s in kitchen if s.name == "kitchen_island")
    a, b = [p for p in island.poses if p.endswith("drawer_main")][:2]
    assert island.truth[frozenset((a, b))].family == "multi"


def test_exact_observations_score_exact_joints(kitchen):
    door = next(s for s in kitchen if s.name == "iai_fridge_main")
    row = run_scene(door, Level(0.0, 0.0), FULL, seed=0)
    (joint,) = row["joints"]
    assert joint["correct"] and joint["family"] == "revolute"
    assert joint["axis_deg"] < 0.01 and joint["axis_m"] < 1e-4 and joint["value_rms_deg"] < 0.01
    assert row["structure"] == [1, 1]


def test_the_screw_needs_the_screw_family():
    scene = screw(20)
    ours = run_scene(scene, Level(5.0, 2.0), FULL, seed=1)["joints"][0]
    base = run_scene(scene, Level(5.0, 2.0), BASELINE, seed=1)["joints"][0]
    assert ours["family"] == "screw" and ours["pitch_error"] < 0.003
    assert base["family"] != "screw" and not base["correct"]


def test_a_tiny_demo_writes_table_plots_and_summary(tmp_path, capsys):
    out = tmp_path / "est"
    argv = ["demo", "estimation", "--only", "mechanisms", "--noise", "5,2", "--steps", "8"]
    assert cli([*argv, "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert [lv["outliers"] for lv in summary["levels"]] == [0.0, 0.1]
    rows = summary["aggregate"]
    labels = ("5 mm + 2°", "5 mm + 2° + 10% outliers")
    methods = ("kineverse", "baseline")
    assert {(r["method"], r["label"]) for r in rows} == {(m, lb) for m in methods for lb in labels}
    assert all(r["family"][1] == 13 for r in rows)  # the four mechanisms' scored pairs
    by = {(r["method"], r["label"]): r for r in rows}
    for label in labels:  # the richer families never lose what the baseline's explain
        ours, base = by[("kineverse", label)], by[("baseline", label)]
        assert ours["baseline_kinds"][0] >= base["baseline_kinds"][0]
        assert ours["family"][0] > base["family"][0] and ours["honest"] == [13, 13]
    table = (out / "estimation.md").read_text()
    assert "| 5 mm + 2° | kineverse |" in table and "crank-piston" in table
    assert "| ball | base-ball | spherical | spherical ✓ | none ✗ |" in table
    for name in ("estimation_levels.png", "estimation_scenes.png", "summary.json"):
        assert (out / name).stat().st_size > 1000
    assert cli(["demo", "estimation", "--only", "nope"]) == 1
    assert "choose from kitchen, mechanisms, arms" in capsys.readouterr().err


def test_levels_put_the_outliers_at_the_middle_level():
    levels = estimation.levels_with_outliers(estimation.DEFAULT_LEVELS, 0.1)
    assert [(lv.mm, lv.deg, lv.outliers) for lv in levels][-1] == (10.0, 5.0, 0.1)
    assert len(estimation.levels_with_outliers([(1, 1)], 0.0)) == 1
