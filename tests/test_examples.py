"""Every script in examples/ runs on its own and does what its docstring says."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("[0-9]*.py"))


def test_there_are_examples():
    assert len(EXAMPLES) >= 4


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs(script):
    result = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=180
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip()


def test_example_results_are_right():
    sys.path.insert(0, str(EXAMPLES[0].parent))
    try:
        import importlib

        fk = importlib.import_module("01_forward_kinematics").main()
        assert fk["gripper"][0] > 0.5  # reaching forward
        wheel = importlib.import_module("03_custom_joint").main()
        assert wheel["x"] == pytest.approx(0.2 * 3.141592653589793, abs=1e-12)
        reach = importlib.import_module("04_qp_reach").main()
        assert reach["error"] < 1e-3
    finally:
        sys.path.remove(str(EXAMPLES[0].parent))
