"""Optional parts fail with one clear message naming their pip extra."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Makes the named modules unimportable in a subprocess, as if not installed.
BLOCK = """
import sys
class _Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {blocked!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None
sys.meta_path.insert(0, _Blocker())
"""


def _run(blocked: set[str], code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", BLOCK.format(blocked=blocked) + code],
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("module", "blocked", "extra"),
    [("kineverse.geometry", {"coal"}, "geometry"), ("kineverse.network", {"zenoh"}, "network")],
)
def test_a_layer_without_its_extra_names_the_extra(module, blocked, extra):
    result = _run(
        blocked,
        f"from kineverse.errors import MissingExtraError\n"
        f"try:\n    import {module}\n"
        f"except MissingExtraError as e:\n    print(e.extra, '|', e)\n",
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"{extra} | {module} needs ")
    assert f"pip install 'kineverse-framework[{extra}]'" in result.stdout


def test_network_commands_without_zenoh_print_the_extra_and_exit_nonzero():
    result = _run(
        {"zenoh"}, "from kineverse.cli import main\nsys.exit(main(['list', '--timeout', '1']))"
    )
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    assert "kineverse-framework[network]" in result.stderr


def test_the_gallery_without_example_robot_data_names_the_robots_extra(tmp_path):
    code = (
        "import sysconfig, pathlib\n"
        f"sysconfig.get_paths = lambda: {{'purelib': {str(tmp_path)!r}}}\n"
        "from kineverse.demos import gallery\n"
        "from kineverse.errors import MissingExtraError\n"
        "try:\n    gallery.pr2()\nexcept MissingExtraError as e:\n    print(e.extra, e)\n"
    )
    result = _run(set(), code)
    assert result.stdout.startswith("robots "), result.stdout + result.stderr


def test_the_all_extra_holds_every_other_runtime_extra():
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = meta["optional-dependencies"]
    (entry,) = extras["all"]
    named = set(entry.split("[", 1)[1].rstrip("]").split(","))
    assert entry.startswith(meta["name"] + "[")
    assert named == set(extras) - {"all", "test", "docs"}


#: what `pip install -e ".[plot]"` (the README's first command) leaves out
NOT_IN_PLOT = {
    "daqp", "coal", "zenoh", "mujoco", "viser", "trimesh", "coacd", "scipy", "cyclonedds",
    "rosbags", "mcap", "pinocchio", "example_robot_data", "tqdm", "xacrodoc", "proxsuite",
}  # fmt: skip


def test_the_readme_main_job_needs_only_the_plot_extra(tmp_path):
    out = tmp_path / "diffdrive.png"
    args = ["demo", "diffdrive", "--out", str(out)]
    code = f"from kineverse.cli import main\nsys.exit(main({args!r}))"
    result = _run(NOT_IN_PLOT, code)
    assert result.returncode == 0, result.stderr
    assert out.stat().st_size > 0


def test_every_help_page_builds_without_optional_extras():
    result = _run(NOT_IN_PLOT, "from kineverse.cli import main\nsys.exit(main(['demo', '--help']))")
    assert result.returncode == 0, result.stderr
    assert "pushing" in result.stdout


@pytest.mark.parametrize(
    "args",
    [
        ["demo", "lockbox", "--record", "x.mcap"],
        ["demo", "tracker", "--record", "--samples", "1"],
        ["demo", "pushing", "--record", "--robot", "pr2"],
        ["view", "--replay", "x.mcap"],
    ],
)
def test_recording_without_the_record_extra_names_it_before_any_work(args, tmp_path):
    code = f"import os\nos.chdir({str(tmp_path)!r})\nfrom kineverse.cli import main\n"
    result = _run({"mcap", "rosbags"}, code + f"sys.exit(main({args!r}))")
    assert result.returncode != 0 and "Traceback" not in result.stderr, result.stderr
    assert "kineverse-framework[" in result.stderr and "record" in result.stderr
    assert not list(tmp_path.iterdir())  # nothing ran


def test_the_viewer_without_viser_names_the_distribution_and_extra():
    code = "from kineverse.cli import main\nsys.exit(main(['view', 'x.urdf']))"
    result = _run({"viser"}, code)
    assert result.returncode != 0 and "Traceback" not in result.stderr, result.stderr
    assert "pip install 'kineverse-framework[viewer]'" in result.stderr
