"""The shipped models (kineverse.assets): found by name and by package:// URI, with origins."""

import pytest

from kineverse import KineverseError, assets
from kineverse.kinematics import PackageResolver, load_urdf
from kineverse.model import Model


def test_every_shipped_package_has_its_origin_and_license():
    assert set(assets.names()) == {
        "fetch_description",
        "iai_kitchen",
        "kineverse",
        "kineverse_experiment_world",
    }
    for name in assets.names():
        origin = (assets.path(name) / "ORIGIN.md").read_text()
        assert "License" in origin and "Origin" in origin, name
    assert "CC BY-NC-SA 4.0" in (assets.path("fetch_description") / "ORIGIN.md").read_text()


def test_unknown_names_are_refused_with_the_valid_ones_listed():
    with pytest.raises(KineverseError, match="there are: fetch_description, iai_kitchen"):
        assets.path("nope")
    with pytest.raises(KineverseError, match="no shipped asset package"):
        assets.path("../kineverse")
    with pytest.raises(KineverseError, match="there are: cabinet, fetch, fetch_thesis, iai_"):
        assets.urdf("pr3")  # pr2 is known: example-robot-data's (tests/test_kitchen.py)


def test_package_uris_of_shipped_packages_resolve_without_ros_package_path(monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    path = PackageResolver().resolve("package://iai_kitchen/meshes/handles/Handle80.obj")
    assert path is not None and path.is_file()
    assert PackageResolver().resolve("package://_private/x") is None


@pytest.mark.parametrize(
    "name", ["iai_kitchen", "fetch", "fetch_thesis", "testbot", "microwave", "cabinet"]
)
def test_every_shipped_model_loads_with_its_meshes(name):
    model = Model()
    obj = load_urdf(model, assets.urdf(name), prefix=name)
    assert len(model.get(obj).links) > 1
