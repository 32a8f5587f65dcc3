"""The models the demos, tests and examples use, shipped with Kineverse.

Each folder is a ROS package directory (``package://<name>/...`` URIs resolve against it,
built into the URDF loader's package resolution) carrying its upstream license and origin
in ``ORIGIN.md``:

* ``iai_kitchen`` — the IAI kitchen of the University of Bremen (code-iai/iai_maps,
  BSD-style): ``urdf_obj/IAI_kitchen.urdf``, the model of the thesis' experiments.
* ``fetch_description`` — the Fetch robot (ZebraDevs/fetch_ros), **CC BY-NC-SA 4.0
  (non-commercial)**: ``robots/fetch.urdf`` with its meshes.
* ``kineverse_experiment_world`` — the thesis' showcase URDFs and mechanism meshes (MIT).
* ``kineverse`` — ``urdf/testbot.urdf`` and ``urdf/microwave.urdf`` (MIT), and
  ``urdf/cabinet.urdf`` (this project's, MIT).

``urdf("pr2")`` is not shipped: it is example-robot-data's PR2, installed with the
``robots`` extra (a :class:`~kineverse.errors.MissingExtraError` names it otherwise).

>>> from kineverse import assets
>>> (assets.path("iai_kitchen") / "urdf_obj" / "IAI_kitchen.urdf").is_file()
True
"""

from __future__ import annotations

import sysconfig
from pathlib import Path as FilePath

from .._extras import install_hint
from ..errors import KineverseError, MissingExtraError

__all__ = ["ROOT", "names", "path", "urdf"]

ROOT = FilePath(__file__).resolve().parent
"""The folder holding the shipped packages."""

_URDFS = {
    "iai_kitchen": "iai_kitchen/urdf_obj/IAI_kitchen.urdf",
    "fetch": "fetch_description/robots/fetch.urdf",
    "fetch_thesis": "kineverse_experiment_world/urdf/fetch.urdf",
    "testbot": "kineverse/urdf/testbot.urdf",
    "microwave": "kineverse/urdf/microwave.urdf",
    "cabinet": "kineverse/urdf/cabinet.urdf",
}


def names() -> list[str]:
    """The names of the shipped packages (``package://`` names)."""
    return sorted(p.name for p in ROOT.iterdir() if p.is_dir() and not p.name.startswith("_"))


def path(name: str) -> FilePath:
    """The folder of the shipped package ``name`` (e.g. ``"iai_kitchen"``)."""
    folder = ROOT / name
    if not name or "/" in name or name.startswith((".", "_")) or not folder.is_dir():
        raise KineverseError(f"no shipped asset package {name!r}; there are: {', '.join(names())}")
    return folder


#: models of installed packages: name → (pip extra, package share folder, URDF in it)
_INSTALLED = {
    "pr2": ("robots", "example-robot-data", "robots/pr2_description/urdf/pr2.urdf"),
    "panda": ("robots", "example-robot-data", "robots/panda_description/urdf/panda.urdf"),
    "ur5": ("robots", "example-robot-data", "robots/ur_description/urdf/ur5_robot.urdf"),
}


def urdf(name: str) -> FilePath:
    """The URDF file of a shipped model — ``iai_kitchen``, ``fetch``, ``fetch_thesis``,
    ``testbot``, ``microwave``, ``cabinet`` — or of an installed one: ``pr2``,
    ``panda``, ``ur5`` (example-robot-data, extra ``robots``)."""
    if name in _INSTALLED:
        extra, package, file = _INSTALLED[name]
        share = FilePath(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / package
        if not (share / file).is_file():
            raise MissingExtraError(
                f"the {name} model comes from {package}, which is not installed: "
                f"{install_hint(extra)}",
                extra=extra,
                modules=(package.replace("-", "_"),),
            )
        return share / file
    if name not in _URDFS:
        known = ", ".join(sorted([*_URDFS, *_INSTALLED]))
        raise KineverseError(f"no shipped model {name!r}; there are: {known}")
    return ROOT / _URDFS[name]
