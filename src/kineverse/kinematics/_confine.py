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


def confine_meshes(
    value: T,
    resolver: PackageResolver | None = None,
    where: str = "",
    *,
    refused: list[str] | None = None,
) -> T:
    """``value`` (model data: a tree of dicts, lists, tuples and dataclasses) with each
    mesh's ``filename`` re-resolved from its ``uri`` inside the package roots.

    ``resolver`` defaults to ``PackageResolver(confined=True)`` (``ROS_PACKAGE_PATH``); an
    unconfined resolver is made confined. Unchanged parts keep their identity.
    ``refused``: instead of raising, a mesh that cannot be confined gets the ``filename``
    ``""`` (no file: its consumers treat it as missing) and the reason is appended to this
    list (what a mirror does, so that one bad mesh does not stop it following the world).

    Raises:
        GeometryError: a mesh's URI is unknown here or points outside the package roots;
            names the path in ``value`` and the URI (not with ``refused``).
    """
    if resolver is None or not resolver.confined:
        resolver = PackageResolver(
            None if resolver is None else resolver.packages,
            None if resolver is None else resolver.base_dir,
            confined=True,
        )
    return _walk(value, resolver, where, refused)


def _walk(value: Any, resolver: PackageResolver, where: str, refused: list[str] | None) -> Any:
    if isinstance(value, Mesh):
        return _mesh(value, resolver, where, refused)
    if isinstance(value, dict):
        items = {k: _walk(v, resolver, f"{where}/{k}", refused) for k, v in value.items()}
        same = all(items[k] is v for k, v in value.items())
        return value if same else items
    if isinstance(value, (list, tuple)):
        seq = [_walk(v, resolver, f"{where}/{i}", refused) for i, v in enumerate(value)]
        if all(a is b for a, b in zip(seq, value, strict=True)):
            return value
        return seq if isinstance(value, list) else type(value)(seq)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        changed = {}
        for f in dataclasses.fields(value):
            if f.init:
                old = getattr(value, f.name)
                new = _walk(old, resolver, f"{where}/{f.name}", refused)
                if new is not old:
                    changed[f.name] = new
        return dataclasses.replace(value, **changed) if changed else value
    return value


def _mesh(mesh: Mesh, resolver: PackageResolver, where: str, refused: list[str] | None) -> Mesh:
    uri = mesh.uri or mesh.filename
    try:
        path = resolver.resolve(uri)
    except UrdfError as exc:
        problem = f"{where or 'mesh'}: {exc}"
    else:
        if path is not None:
            found = str(path)
            return mesh if mesh.filename == found else dataclasses.replace(mesh, filename=found)
        problem = (
            f"{where or 'mesh'}: mesh {uri[:200]!r} names a package unknown here; pass "
            "packages={name: dir} or set ROS_PACKAGE_PATH"
        )
    if refused is None:
        raise GeometryError(problem)
    refused.append(problem)
    return mesh if mesh.filename == "" else dataclasses.replace(mesh, filename="")
