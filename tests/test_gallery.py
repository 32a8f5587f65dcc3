"""The gallery of Table 4.1: every example builds, passes its defining check and draws."""

import numpy as np
import pytest

from kineverse.cli import main as cli
from kineverse.demos import _gallery_draw, gallery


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


@pytest.mark.parametrize("lift, turn", [(0.0, 0.0), (0.4, 0.3), (0.6, -0.8)])
def test_the_faucets_handle_sits_on_its_base_at_every_lever_position(lift, turn):
    model, state, _ = gallery.faucet()
    values = {s: {"faucet/lift": lift, "faucet/turn": turn}[s.dof] for s in state}
    meshes = {}
    for link in ("base", "handle"):
        body = model.get(f"faucet/links/{link}")
        vertices, _ = _gallery_draw.mesh_arrays(body.visuals[0].geometry.filename)
        pose = _gallery_draw.numeric(body.pose, values)
        meshes[link] = vertices @ pose[:3, :3].T + pose[:3, 3]
    gaps = np.linalg.norm(meshes["handle"][:, None] - meshes["base"][None], axis=2)
    assert gaps.min() < 0.005  # [m] touching, not floating beside the base
    # on top: at full lift the back of its cap dips 2 cm into the column, no further
    assert meshes["handle"][:, 2].min() > meshes["base"][:, 2].max() - 0.025
