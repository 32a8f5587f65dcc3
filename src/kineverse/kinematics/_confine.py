"""Meshes of models that arrive over the network: re-resolved inside the local package roots.

A :class:`Mesh`'s ``filename`` is a path on the machine that parsed the URDF; in a model
received from a peer it is only a claim (``/etc/shadow``). :func:`confine_meshes` replaces
every mesh's ``filename`` by its ``uri`` resolved with a confined :class:`PackageResolver`
of this machine, so that nothing outside the configured packages is ever read.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

from ..errors import GeometryError, UrdfError
from ._packages import PackageResolver
from ._types import Mesh

__all__ = ["confine_meshes"]

T = TypeVar("T")


def confine_meshes(value: T, resolver: PackageResolver | None = None, where: str = "") -> T:
    """``value`` (model data: a tree of dicts, lists, tuples and dataclasses) with each
    mesh's ``filename`` re-resolved from its ``uri`` inside the package roots.

    ``resolver`` defaults to ``PackageResolver(confined=True)`` (``ROS_PACKAGE_PATH``); an
    unconfined resolver is made confined. Unchanged parts keep their identity.

    Raises:
        GeometryError: a mesh's URI is unknown here or points outside the package roots;
            names the path in ``value`` and the URI.
    """
    if resolver is None or not resolver.confined:
        resolver = PackageResolver(
            None if resolver is None else resolver.packages,
            None if resolver is None else resolver.base_dir,
            confined=True,
        )
    return _walk(value, resolver, where)


def _walk(value: Any, resolver: PackageResolver, where: str) -> Any:
    if isinstance(value, Mesh):
        return _mesh(value, resolver, where)
    if isinstance(value, dict):
        items = {k: _walk(v, resolver, f"{where}/{k}") for k, v in value.items()}
        same = all(items[k] is v for k, v in value.items())
        return value if same else items
    if isinstance(value, (list, tuple)):
        seq = [_walk(v, resolver, f"{where}/{i}") for i, v in enumerate(value)]
        if all(a is b for a, b in zip(seq, value, strict=True)):
            return value
        return seq if isinstance(value, list) else type(value)(seq)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        changed = {}
        for f in dataclasses.fields(value):
            if f.init:
                old = getattr(value, f.name)
                new = _walk(old, resolver, f"{where}/{f.name}")
                if new is not old:
                    changed[f.name] = new
        return dataclasses.replace(value, **changed) if changed else value
    return value


def _mesh(mesh: Mesh, resolver: PackageResolver, where: str) -> Mesh:
    uri = mesh.uri or mesh.filename
    try:
        path = resolver.resolve(uri)
    except UrdfError as exc:
        raise GeometryError(f"{where or 'mesh'}: {exc}") from None
    if path is None:
        raise GeometryError(
            f"{where or 'mesh'}: mesh {uri[:200]!r} names a package unknown here; pass "
            "packages={name: dir} or set ROS_PACKAGE_PATH"
        )
    return mesh if mesh.filename == str(path) else dataclasses.replace(mesh, filename=str(path))
