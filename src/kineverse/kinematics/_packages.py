"""Resolving ``package://`` and ``file://`` URIs of URDF files to local paths."""

from __future__ import annotations

import functools
import os
import sysconfig
from collections.abc import Mapping
from pathlib import Path as FilePath
from urllib.parse import unquote, urlparse

from ..assets import ROOT as ASSETS
from ..errors import UrdfError

__all__ = ["PackageResolver"]


class PackageResolver:
    """Finds ``package://<pkg>/<rest>`` files.

    Search order: the explicit ``packages`` map (package name → directory), then every
    directory on ``ROS_PACKAGE_PATH`` (a directory named ``<pkg>`` or holding one, at most
    two levels deep), then the ancestors of the URDF file (``.../<pkg>/urdf/robot.urdf``,
    or a directory beside them named ``<pkg>``), then the packages shipped with Kineverse
    (:mod:`kineverse.assets`: ``iai_kitchen``, ``fetch_description``, ...) and the
    installed ``example-robot-data``.
    ``package:///a/b`` (no package name) is looked up as ``a/b`` under those roots.

    ``confined=True`` (for URDFs and models that arrive over the network): the roots are
    only the ``packages`` directories, ``ROS_PACKAGE_PATH``, ``base_dir``, the shipped
    packages and the installed ones (no ancestors);
    a ``package://`` file must lie inside its package, every other path inside a root,
    after resolving ``..`` and symbolic links. ``/etc/passwd``, ``../../x``,
    ``file:///etc/shadow``, ``package:///etc/passwd`` and ``package://p/../../x`` raise
    :class:`~kineverse.errors.UrdfError` instead of resolving.
    """

    def __init__(
        self,
        packages: Mapping[str, str | os.PathLike[str]] | None = None,
        base_dir: str | os.PathLike[str] | None = None,
        *,
        confined: bool = False,
    ) -> None:
        self.packages = {k: FilePath(v) for k, v in (packages or {}).items()}
        self.base_dir = FilePath(base_dir) if base_dir is not None else None
        self.confined = confined
        self._cache: dict[str, FilePath | None] = {}

    def package_dir(self, name: str) -> FilePath | None:
        if name in self.packages:
            return self.packages[name]
        if name not in self._cache:
            self._cache[name] = self._search(name)
        return self._cache[name]

    def _search(self, name: str) -> FilePath | None:
        for base in _ros_package_path():
            candidates = [base] if base.name == name else []
            candidates += [base / name, *(d / name for d in _subdirs(base))]
            for c in candidates:
                if _is_dir(c):
                    return c
        if self.base_dir is not None and not self.confined:
            for ancestor in [self.base_dir, *self.base_dir.parents]:
                if ancestor.name == name:
                    return ancestor
                if _is_dir(ancestor / name):
                    return ancestor / name
        shipped = ASSETS / name
        if name and not name.startswith((".", "_")) and _is_dir(shipped):
            return shipped
        return _installed().get(name)  # None: a 'package://' of an unknown package

    def roots(self) -> list[FilePath]:
        """The directories searched for ``package:///a/b`` (and, confined, the only places
        a mesh may be)."""
        roots = _ros_package_path()
        if self.confined:
            roots = [*self.packages.values(), *roots]
            if self.base_dir is not None:
                roots.append(self.base_dir)
        elif self.base_dir is not None:
            roots += [self.base_dir, *self.base_dir.parents]
        return [*roots, ASSETS, *_installed().values()]

    def _under_roots(self, inner: str) -> FilePath | None:
        for root in self.roots():
            try:
                if (root / inner).exists():
                    return root / inner
            except (OSError, ValueError):  # a name too long, a NUL byte
                continue
        return None

    def resolve(self, uri: str) -> FilePath | None:
        """The absolute local path of ``uri`` (None if its package is unknown); existence
        unchecked.

        Raises:
            UrdfError: confined, and ``uri`` points outside the package roots.
        """
        path = self._resolve(uri)
        if path is None:
            return None
        if not self.confined:
            return FilePath(os.path.abspath(path))
        real = FilePath(os.path.realpath(path))
        inside = self._package_of(uri)
        allowed = [inside] if inside is not None else self.roots()
        if not any(_within(real, root) for root in allowed):
            where = "its package " + str(inside) if inside is not None else "the package roots"
            raise UrdfError(
                f"mesh {uri[:200]!r} resolves to {str(real)[:200]}, outside {where}; a model "
                "from the network may only use files inside the configured packages "
                "(packages= or ROS_PACKAGE_PATH)"
            )
        return real

    def _package_of(self, uri: str) -> FilePath | None:
        if uri.startswith("package://"):
            name = uri[len("package://") :].partition("/")[0]
            return self.package_dir(name) if name else None
        return None

    def _resolve(self, uri: str) -> FilePath | None:
        if uri.startswith("package://"):
            rest = uri[len("package://") :]
            name, _, inner = rest.partition("/")
            if not name:  # 'package:///a/b': no package name, find a/b under a search root
                return self._under_roots(unquote(inner.lstrip("/")))
            root = self.package_dir(name)
            return None if root is None else root / unquote(inner)
        if uri.startswith("file://"):
            return FilePath(unquote(urlparse(uri).path))
        path = FilePath(uri)
        if not path.is_absolute() and self.base_dir is not None:
            path = self.base_dir / path
        return path


def _within(path: FilePath, root: FilePath) -> bool:
    return path.is_relative_to(os.path.realpath(root))


@functools.cache
def _installed() -> dict[str, FilePath]:
    """Robot description packages installed from PyPI (found without ROS_PACKAGE_PATH):
    ``example-robot-data`` (the PR2 and other robots of the demos), where its wheel puts
    it (``<site-packages>/cmeel.prefix/share/example-robot-data``)."""
    share = FilePath(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share"
    found = share / "example-robot-data"
    return {"example-robot-data": found} if _is_dir(found) else {}


def _ros_package_path() -> list[FilePath]:
    return [FilePath(r) for r in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if r]


def _is_dir(path: FilePath) -> bool:
    try:
        return path.is_dir()
    except (OSError, ValueError):
        return False


def _subdirs(base: FilePath) -> list[FilePath]:
    try:
        return [d for d in base.iterdir() if d.is_dir()]
    except OSError:
        return []
