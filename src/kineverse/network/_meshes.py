"""Meshes of received models, re-resolved inside this machine's package roots.

A model that arrives from the server was written by whichever peer submitted it: its
meshes' ``filename`` values are paths on that peer's machine, or a claim (``/etc/shadow``).
Mirrors therefore pass everything they receive through :class:`MeshGuard`, which replaces
each mesh's ``filename`` by its URI resolved inside the local package roots (``packages=``,
``ROS_PACKAGE_PATH``, the shipped and the installed packages; see
:func:`~kineverse.kinematics.confine_meshes`). A mesh that does not resolve there keeps no
file (``filename=""``: viewers, scenes and simulators treat it as missing), is counted in
:attr:`MeshGuard.refused` and warned about once; the mirror keeps following the world.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from typing import TypeVar

from ..kinematics import PackageResolver, confine_meshes

__all__ = ["MeshGuard"]

T = TypeVar("T")

#: The refusals a guard remembers (the newest).
KEEP = 100


class MeshGuard:
    """Confines the meshes of received values (see the module docs)."""

    def __init__(self, packages: Mapping[str, str | os.PathLike[str]] | None = None) -> None:
        self.resolver = PackageResolver(packages, confined=True)
        #: Why meshes were dropped, newest last (at most :data:`KEEP`).
        self.refused: list[str] = []
        self._warned: set[str] = set()

    def __call__(self, value: T, where: str = "") -> T:
        found: list[str] = []
        confined = confine_meshes(value, self.resolver, where, refused=found)
        for problem in found:
            if problem not in self._warned and len(self._warned) < KEEP:
                self._warned.add(problem)
                warnings.warn(
                    f"{problem} — a received model may only name files inside this "
                    "machine's packages: the mesh is dropped",
                    RuntimeWarning,
                    stacklevel=2,
                )
        self.refused = (self.refused + found)[-KEEP:]
        return confined
