"""The gallery of Table 4.1: every example builds, passes its defining check and draws."""

import pytest

from kineverse.cli import main as cli
from kineverse.demos import gallery


@pytest.mark.parametrize("example", gallery.EXAMPLES, ids=lambda e: e.name)
def test_each_example_passes_its_defining_check(example, tmp_path):
    model, state, check = example.build()
    assert check(), example.name
    out = gallery.render(model, state, tmp_path / f"{example.name}.png", example.capability)
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_demo_gallery_writes_pictures_and_the_table(tmp_path, capsys):
    assert (
        cli(
            [
                "demo",
                "gallery",
                "--out",
                str(tmp_path),
                "--only",
                "crank_slider",
                "--only",
                "four_bar",
            ]
        )
        == 0
    )
    table = (tmp_path / "table_4_1.md").read_text()
    assert "kinematic loop (four-bar) | ✗ | ✗ | ✓" in table
    assert (tmp_path / "crank_slider.png").exists()
