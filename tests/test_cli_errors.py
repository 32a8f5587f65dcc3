"""Command-line mistakes end in one line saying what is wrong, never in a traceback."""

from __future__ import annotations

import json
import subprocess
import sys

from kineverse import assets
from kineverse.cli import main
from test_cli_upload import server  # noqa: F401  (fixture)


def test_an_unknown_gallery_example_lists_the_valid_ones(tmp_path, capsys):
    assert main(["demo", "gallery", "--out", str(tmp_path), "--only", "nope"]) == 1
    err = capsys.readouterr().err
    assert "no gallery example 'nope'; there are: " in err and "four_bar" in err
    assert not (tmp_path / "table_4_1.md").exists()


def test_a_closed_pipe_ends_quietly():
    fk = [sys.executable, "-m", "kineverse", "fk", str(assets.urdf("testbot"))]
    producer = subprocess.Popen(fk, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert producer.stdout is not None
    producer.stdout.readline()
    producer.stdout.close()  # like `| head -1`
    _, err = producer.communicate(timeout=120)
    assert producer.returncode == 0 and b"Traceback" not in err


def test_saving_into_a_missing_directory_is_a_clear_error(server, capsys):  # noqa: F811
    flags, _ = server
    assert main(["save", "/nonexistent/dir/x.json", *flags]) == 1
    assert "cannot write /nonexistent/dir/x.json: No such file or directory" in (
        capsys.readouterr().err
    )


def test_set_moves_a_joint_echo_frames_shows_it_and_export_urdf_writes_it(
    server,  # noqa: F811
    capsys,
    tmp_path,
):
    flags, _ = server
    assert main(["upload", str(assets.urdf("testbot")), "--prefix", "bot", *flags]) == 0
    cmd = [sys.executable, "-m", "kineverse", "publish-frames", "--rate", "50", *flags]
    publisher = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "publishing" in publisher.stdout.readline()
        setter = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "kineverse",
                "set",
                "bot/joints/x_rail_joint=0.25",
                "--duration",
                "30",
                *flags,
            ],
            stderr=subprocess.PIPE,
        )
        try:
            for _ in range(100):  # echo until the published state shows up (bounded)
                assert main(["echo-frames", *flags]) == 0
                line = json.loads(capsys.readouterr().out.splitlines()[-1])
                if abs(line["frames"]["bot/links/rail_link"][0] - 0.25) < 1e-9:
                    break
            else:
                raise AssertionError("the set value never reached the frames")
        finally:
            setter.kill()
            setter.wait(timeout=10)
    finally:
        publisher.kill()
        publisher.wait(timeout=10)
    out = tmp_path / "bot.urdf"
    assert main(["export-urdf", "bot", "--out", str(out), *flags]) == 0
    assert "<robot" in out.read_text() and 'name="x_rail_joint"' in out.read_text()
    # a robot uploaded on a base joint exports without it (URDF has no frame outside)
    mobile = ["upload", str(assets.urdf("testbot")), "--prefix", "mobile", "--base", "omni"]
    assert main([*mobile, *flags]) == 0
    capsys.readouterr()
    assert main(["export-urdf", "mobile", "--out", str(out), *flags]) == 0
    assert "left out joint 'base' (OmniBaseJoint" in capsys.readouterr().err
    text = out.read_text()
    assert 'name="base"' not in text and 'name="x_rail_joint"' in text


def test_a_client_of_the_wrong_world_hears_which_worlds_are_served(server, capsys):  # noqa: F811
    _, endpoint = server  # the fixture serves world "up"
    assert main(["list", "--connect", endpoint, "--timeout", "1"]) == 1
    assert "the servers reachable here serve 'up': pass --world NAME" in capsys.readouterr().err
