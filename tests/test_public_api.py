import importlib
import pathlib
import re
import subprocess
import sys

import pytest

import kineverse
import kineverse.apps as kapps
import kineverse.assets
import kineverse.estimation as kest
import kineverse.geometry as kgeo
import kineverse.interop.mcap as kmcap
import kineverse.interop.ros2 as kros2
import kineverse.kinematics as kkin
import kineverse.math as km
import kineverse.model as kmodel
import kineverse.motion as kmotion
import kineverse.network as knet
import kineverse.sim as ksim
import kineverse.viewer as kview

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "module",
    [
        kineverse,
        km,
        kmodel,
        kkin,
        kgeo,
        kest,
        kmotion,
        knet,
        ksim,
        kapps,
        kview,
        kmcap,
        kros2,
        kineverse.errors,
        kineverse.assets,
    ],
)
def test_every_exported_name_exists(module):
    for name in module.__all__:
        assert getattr(module, name) is not None, name


def test_math_layer_imports_without_higher_layers_or_plotting():
    code = (
        "import sys, kineverse.math; "
        "bad = [m for m in ('matplotlib', 'coal', 'zenoh', 'viser', 'daqp', "
        "'kineverse.cli', 'kineverse.demos') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_math_sources_import_no_higher_layer():
    for path in (ROOT / "src" / "kineverse" / "math").glob("*.py"):
        text = path.read_text()
        assert not re.search(
            r"from \.\.(model|kinematics|geometry|motion|network|cli|demos)", text
        ), path


def python_blocks(path):
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_documentation_examples_run(doc, monkeypatch):
    monkeypatch.chdir(ROOT)  # examples use paths relative to the project root, like the README
    for i, block in enumerate(python_blocks(doc)):
        namespace = {"__name__": f"doc_example_{i}"}
        exec(compile(block, f"{doc.name}[{i}]", "exec"), namespace)


def test_py_typed_marker_is_shipped():
    spec = importlib.util.find_spec("kineverse")
    assert (pathlib.Path(spec.origin).parent / "py.typed").exists()


def test_recording_a_run_imports_no_network_layer(tmp_path):
    code = (
        "import sys\n"
        "import kineverse.math as km\n"
        "from kineverse import assets\n"
        "from kineverse.interop.mcap import write_recording\n"
        "from kineverse.kinematics import load_urdf\n"
        "from kineverse.model import Model\n"
        "m = Model(); load_urdf(m, assets.urdf('testbot'), prefix='bot')\n"
        "q = km.Position('bot/joints/elbow_joint')\n"
        f"out = {str(tmp_path / 'run.mcap')!r}\n"
        "write_recording(out, m, [(0.0, {q: 0.1}), (0.1, {q: 0.2})])\n"
        "bad = [m for m in ('zenoh', 'kineverse.network') if m in sys.modules]\n"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "run.mcap").stat().st_size > 0
