"""The public mesh loader (kinematics.load_mesh) that geometry and the simulation share."""

import numpy as np
import pytest

from kineverse.errors import GeometryError
from kineverse.kinematics import Mesh, load_mesh
from robots import DATA


def test_every_shipped_format_loads_as_triangles_with_the_scale_applied():
    dae = DATA / "fetch_description" / "meshes" / "torso_lift_link.dae"
    stl = DATA / "kineverse" / "meshes" / "suzanne.stl"
    for file in (dae, stl):
        vertices, faces = load_mesh(file)
        assert vertices.shape[1] == 3 and faces.shape[1] == 3
        assert faces.min() >= 0 and faces.max() < len(vertices)
    scaled = load_mesh(Mesh(str(stl), scale=(2.0, 1.0, 0.5)))
    assert np.allclose(scaled.vertices, load_mesh(stl).vertices * [2.0, 1.0, 0.5])


def test_bad_mesh_files_give_a_geometry_error_naming_the_file(tmp_path):
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    for bad, why in ((tmp_path / "missing.stl", "cannot read"), (flat, "degenerate")):
        with pytest.raises(GeometryError, match=why) as err:
            load_mesh(bad)
        assert bad.name in str(err.value)
