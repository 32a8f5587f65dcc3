"""`kineverse estimate`: observation files (JSON lines, MCAP) in, a learned model out —
saved, uploaded to a real server, printed per edge; bad files get typed errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kineverse import assets
from kineverse.cli import main
from kineverse.errors import EstimationError
from kineverse.estimation import read_observations, write_observations
from kineverse.kinematics import ForwardKinematics, load_urdf
from kineverse.model import Model
from kineverse.network import ModelClient, open_session
from test_cli_upload import server  # noqa: F401  (a real `kineverse serve` on 127.0.0.1)
from test_estimation import scene


@pytest.fixture(scope="module")
def cabinet_file(tmp_path_factory):
    obs, _ = scene(np.random.default_rng(1))
    path = tmp_path_factory.mktemp("obs") / "cabinet.jsonl"
    write_observations(path, obs, np.arange(150) * 0.1, sigma=(0.005, np.radians(2.0)))
    return path, obs


def test_json_lines_round_trip_and_quaternion_rows(tmp_path, cabinet_file):
    path, obs = cabinet_file
    back = read_observations(path)
    assert list(back.poses) == list(obs) and back.dropped == 0
    assert np.allclose(back.poses["lid"], obs["lid"]) and np.allclose(back.times[:2], [0, 0.1])
    assert back.noise.position == pytest.approx(0.005)
    # xyz + quaternion (x, y, z, w) lines; a time step missing a part is dropped
    s = np.sin(0.25)
    lines = [
        {"part": "a", "t": 0, "xyz": [0, 0, 0], "quat": [0, 0, 0, 1]},
        {"part": "b", "t": 0, "xyz": [1, 2, 3], "quat": [0, 0, s, np.cos(0.25)]},
        {"part": "a", "t": 1, "xyz": [0, 0, 0], "quat": [0, 0, 0, 1]},
    ]
    (tmp_path / "q.jsonl").write_text("\n".join(json.dumps(x) for x in lines) + "\n\n")
    q = read_observations(tmp_path / "q.jsonl")
    assert q.dropped == 1 and q.noise is None
    assert np.allclose(q.poses["b"][0, :3, 3], [1, 2, 3])
    assert q.poses["b"][0, 0, 1] == pytest.approx(-np.sin(0.5))


@pytest.mark.parametrize(
    ("lines", "match"),
    [
        (["{"], r"q\.jsonl:1: not JSON"),
        (["[1, 2]"], "must be a JSON object"),
        ([{"t": 0, "pose": np.eye(4).tolist()}], '"part" must be'),
        ([{"part": "a", "t": "x", "pose": np.eye(4).tolist()}], '"t" must be'),
        ([{"part": "a", "t": 0}], 'needs "pose"'),
        ([{"part": "a", "t": 0, "pose": (2 * np.eye(4)).tolist()}], "bottom row"),
        ([{"part": "a", "t": 0, "xyz": [0, 0], "quat": [0, 0, 0, 1]}], "xyz needs 3"),
        ([{"part": "a", "t": 0, "xyz": [0, 0, 0], "quat": [0, 0, 0, 2]}], "norm"),
        ([{"part": "a", "t": 0, "pose": np.eye(4).tolist(), "sigma": [0, 1]}], "positive"),
        ([{"part": "a", "t": 0, "pose": np.eye(4).tolist()}] * 2, "observed twice"),
        ([], "no observations"),
        (
            [{"part": "a", "t": 0, "pose": np.eye(4).tolist()},
             {"part": "b", "t": 1, "pose": np.eye(4).tolist()}],
            "no time step has every part",
        ),
    ],
)  # fmt: skip
def test_bad_observation_files_raise_typed_errors_naming_the_line(tmp_path, lines, match):
    path = tmp_path / "q.jsonl"
    path.write_text("\n".join(x if isinstance(x, str) else json.dumps(x) for x in lines))
    with pytest.raises(EstimationError, match=match):
        read_observations(path)


def test_estimate_prints_edges_and_saves_a_model_that_loads(tmp_path, cabinet_file, capsys):
    path, _ = cabinet_file
    out = tmp_path / "cabinet.json"
    args = [str(path), "--root", "base", "--json", "--out", str(out), "--parent", "world"]
    assert main(["estimate", *args]) == 0
    summary = json.loads(capsys.readouterr().out)
    families = {(e["parent"], e["child"]): e["family"] for e in summary["edges"]}
    assert families[("base", "drawer")] == "prismatic" and families[("base", "lid")] == "screw"
    lid = next(e for e in summary["edges"] if e["child"] == "lid")
    assert abs(abs(lid["pitch"]) - 0.02) < 0.005 and len(lid["values"]) == 150
    assert set(lid["std"]) >= {"axis_deg"} and 0.75 < lid["inliers"] <= 1
    model = Model.load(json.loads(out.read_text()))
    assert "create cabinet/joints/lid" in model.tags and model.has("world")
    assert "create cabinet/joints/base__base" in model.tags  # the root fixed to the world
    # readable table without --json
    assert main(["estimate", str(path), "--root", "base"]) == 0
    assert "base -> lid: screw" in capsys.readouterr().out


def test_bad_files_and_flags_exit_1_with_a_message(tmp_path, cabinet_file, capsys):
    path, _ = cabinet_file
    (tmp_path / "bad.jsonl").write_text('{"part": "a", "t": 0}\n')
    cases = [
        ([str(tmp_path / "missing.jsonl")], "cannot read the observations"),
        ([str(tmp_path / "bad.jsonl")], "bad.jsonl:1"),
        ([str(path), "--root", "nope"], "root 'nope' is not an observed part"),
        ([str(path), "--families", "revolute,spline"], "unknown families"),
        ([str(path), "--frames", "base,nope"], "no parts nope"),
        ([str(path), "--sigma-position", "0"], "must be positive"),
    ]
    for argv, message in cases:
        assert main(["estimate", *argv]) == 1
        assert message in capsys.readouterr().err


def test_an_mcap_recording_of_the_microwave_gives_its_joints(tmp_path, capsys):
    pytest.importorskip("mcap")
    from kineverse.interop.mcap import write_recording

    model = Model()
    root = load_urdf(model, assets.urdf("microwave"))
    fk = ForwardKinematics(model, root, backend="casadi")
    door, button = (s for s in fk.symbols)
    q = np.linspace(0, 1, 40)
    samples = [
        (0.1 * k, {door: 1.5 * np.sin(np.pi * v), button: -0.02 * np.sin(2 * np.pi * v) ** 2})
        for k, v in enumerate(q)
    ]
    path = tmp_path / "microwave.mcap"
    write_recording(path, model, samples)
    argv = ["estimate", str(path), "--json", "--sigma-position", "1e-4", "--sigma-deg", "0.01"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["parts"] == ["microwave_body", "microwave_button", "microwave_door"]
    families = {e["child"]: e["family"] for e in summary["edges"]}
    assert families == {"microwave_door": "revolute", "microwave_button": "prismatic"}
    door_edge = next(e for e in summary["edges"] if e["child"] == "microwave_door")
    assert abs(abs(door_edge["axis"][2]) - 1) < 1e-3  # the URDF's door axis is z
    opened = 1.5 * np.sin(np.pi * q).max()
    assert door_edge["range"][1] - door_edge["range"][0] == pytest.approx(opened, abs=1e-4)
    (tmp_path / "broken.mcap").write_bytes(path.read_bytes()[:200])
    assert main(["estimate", str(tmp_path / "broken.mcap")]) == 1
    assert "cannot read the recording" in capsys.readouterr().err


def test_upload_sends_the_learned_model_to_a_real_server(server, cabinet_file, capsys):  # noqa: F811
    flags, endpoint = server
    world = flags[1]
    path, _ = cabinet_file
    argv = ["estimate", str(path), "--root", "base", "--upload", "--parent", "world", *flags]
    assert main([*argv, "--prefix", "cab"]) == 0
    assert "uploaded" in capsys.readouterr().err
    session = open_session(connect=[endpoint])
    try:
        client = ModelClient(session, world, timeout=20)
        try:
            assert client.has("cab/joints/lid") and client.has("world")
            assert {"cab/links/drawer", "cab/links/lid"} <= {str(p) for p in client.paths("cab")}
        finally:
            client.close()
    finally:
        session.close()
    # a second upload under the same prefix is refused; the world frame is reused
    assert main([*argv, "--prefix", "cab"]) == 1
    assert "cab exists already" in capsys.readouterr().err
    assert main([*argv, "--prefix", "cab2"]) == 0


def test_a_part_sliding_on_a_table_is_planar_with_three_values(tmp_path, capsys):
    rng = np.random.default_rng(3)
    t = np.linspace(0, 2 * np.pi, 60)
    x, y, yaw = 0.3 * np.sin(t), 0.2 * np.sin(2 * t + 0.5), 0.8 * np.sin(3 * t)
    puck = np.tile(np.eye(4), (60, 1, 1))
    puck[:, 0, 0] = puck[:, 1, 1] = np.cos(yaw)
    puck[:, 0, 1], puck[:, 1, 0] = -np.sin(yaw), np.sin(yaw)
    puck[:, :3, 3] = np.c_[x, y, np.full(60, 0.75)] + rng.normal(scale=0.001, size=(60, 3))
    path = tmp_path / "table.jsonl"
    write_observations(path, {"table": np.tile(np.eye(4), (60, 1, 1)), "puck": puck}, t)
    argv = ["estimate", str(path), "--sigma-position", "0.002", "--sigma-deg", "0.5"]
    assert main([*argv, "--json", "--out", str(tmp_path / "table.json")]) == 0
    (edge,) = json.loads(capsys.readouterr().out)["edges"]
    assert edge["family"] == "planar" and abs(abs(edge["axis"][2]) - 1) < 0.01
    assert len(edge["values"]) == 60 and len(edge["values"][0]) == 3
    assert len(edge["range"][0]) == 3
    assert Model.load(json.loads((tmp_path / "table.json").read_text())).has("table")
    assert main(argv) == 0
    assert "table -> puck: planar" in capsys.readouterr().out
