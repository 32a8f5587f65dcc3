"""kineverse demo tracker: the thesis' protocol on tiny settings (the full run is the
demo's and the benchmark's job)."""

import csv
import json
import subprocess
import sys

import numpy as np

from kineverse.cli import main as cli
from kineverse.demos import tracker
from kineverse.demos._tracker_protocol import noise
from robots import URDFS

#: (DoF, poses) of the original script's 22 configurations (experiments.md §5.2)
CONFIGURATIONS = [
    (1, 5), (2, 8), (3, 16), (4, 18), (5, 20), (6, 22), (7, 24), (8, 26), (9, 30), (10, 32),
    (11, 34), (12, 36), (13, 38), (15, 42), (16, 43), (17, 44), (18, 45), (19, 50), (20, 54),
    (21, 56), (22, 58), (23, 60),
]  # fmt: skip


def test_kitchen_protocol_writes_table_figure_and_the_22_configurations(tmp_path):
    summary = tracker.main(
        samples=2, noise_steps=2, max_iterations=4, method="thesis", out=tmp_path,
        progress=False, backend="casadi",
    )  # fmt: skip
    assert (summary["dof"], summary["poses"]) == (23, 60)
    with open(summary["csv"]) as f:
        rows = list(csv.DictReader(f))
    pairs = sorted({(int(r["DoF"]), int(r["Poses"])) for r in rows})
    assert pairs == CONFIGURATIONS
    assert len(rows) == 22 * 2 * 2  # configurations × levels × (per level, cumulative)
    first, second = summary["per_level"]
    assert first["sigma_lin"] == 0 and first["mean_error"] < 1e-3
    assert second["sigma_lin"] == 0.15 and second["mean_error"] > first["mean_error"]
    assert summary["cumulative"][0] == first
    table = (tmp_path / "table_4_2.md").read_text()
    assert "per level" in table and "cumulative" in table
    assert (tmp_path / "fig_4_20.png").stat().st_size > 10_000


def test_any_urdf_through_the_command_line_prints_the_per_level_json(tmp_path, capsys):
    code = cli(
        ["demo", "tracker", "--urdf", str(URDFS["microwave"]), "--samples", "3",
         "--noise-steps", "3", "--seed", "1", "--out", str(tmp_path), "--json"]
    )  # fmt: skip
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["dof"] == 2 and len(doc["per_level"]) == 3
    assert {"sigma_lin", "mean_error", "sd_error", "max_error", "mean_iterations"} <= set(
        doc["per_level"][0]
    )
    assert doc["per_level"][0]["mean_error"] < 1e-6  # noise-free


def test_a_malformed_package_flag_is_an_error_exit(capsys):
    assert cli(["demo", "tracker", "--urdf", str(URDFS["testbot"]), "--package", "x"]) == 1
    assert "NAME=DIR" in capsys.readouterr().err


def test_the_command_has_help():
    out = subprocess.run(
        [sys.executable, "-m", "kineverse", "demo", "tracker", "--help"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for flag in ("--samples", "--max-iterations", "--noise-steps", "--seed", "--method",
                 "--out", "--thesis-compat", "--json", "--urdf", "--package"):  # fmt: skip
        assert flag in out


def test_noise_is_rigid_with_the_thesis_spread_and_quarter_sphere_directions():
    rng = np.random.default_rng(0)
    N = noise(rng, 20000, 0.15, 0.17453, quarter=False)
    R = N[:, :3, :3]
    assert np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max() < 1e-12
    assert abs(np.linalg.norm(N[:, :3, 3], axis=1).std() - 0.15 * np.sqrt(1 - 2 / np.pi)) < 0.005
    assert abs(np.sqrt(np.mean(np.sum(N[:, :3, 3] ** 2, axis=1))) - 0.15) < 0.005
    assert abs(N[:, :3, 3].mean(axis=0)).max() < 0.005  # uniform directions
    angles = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert abs(np.sqrt(np.mean(angles**2)) - 0.17453) < 0.005
    Q = noise(rng, 20000, 0.15, 0.0, quarter=True)[:, :3, 3]
    # directions on the quarter sphere y, z ≥ 0, signed by the normal length
    assert (np.sign(Q[:, 1]) == np.sign(Q[:, 2])).all()
