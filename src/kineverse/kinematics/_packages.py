"""Resolving ``package://`` and ``file://`` URIs of URDF files to local paths."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path as FilePath
from urllib.parse import unquote, urlparse

from ..assets import ROOT as ASSETS

__all__ = ["PackageResolver"]


class PackageResolver:
    """Finds ``package://<pkg>/<rest>`` files.

    Search order: the explicit ``packages`` map (package name → directory), then every
    directory on ``ROS_PACKAGE_PATH`` (a directory named ``<pkg>`` or holding one, at most
    two levels deep), then the ancestors of the URDF file (``.../<pkg>/urdf/robot.urdf``,
    or a directory beside them named ``<pkg>``), then the packages shipped with Kineverse
    (:mod:`kineverse.assets`: ``iai_kitchen``, ``fetch_description``, ...).
    ``package:///a/b`` (no package name) is looked up as ``a/b`` under those roots.
    """

    def __init__(
        self,
        packages: Mapping[str, str | os.PathLike[str]] | None = None,
        base_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        self.packages = {k: FilePath(v) for k, v in (packages or {}).items()}
        self.base_dir = FilePath(base_dir) if base_dir is not None else None
        self._cache: dict[str, FilePath | None] = {}

    def package_dir(self, name: str) -> FilePath | None:
        if name in self.packages:
            return self.packages[name]
        if name not in self._cache:
            self._cache[name] = self._search(name)
        return self._cache[name]

    def _search(self, name: str) -> FilePath | None:
        for root in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
            base = FilePath(root)
            candidates = [base] if base.name == name else []
            candidates += [base / name, *(d / name for d in _subdirs(base))]
            for c in candidates:
                if c.is_dir():
                    return c
        if self.base_dir is not None:
            for ancestor in [self.base_dir, *self.base_dir.parents]:
                if ancestor.name == name:
                    return ancestor
                if (ancestor / name).is_dir():
                    return ancestor / name
        shipped = ASSETS / name
        if name and not name.startswith((".", "_")) and shipped.is_dir():
            return shipped
        return None  # a 'package://' of an unknown package resolves to None

    def _roots(self) -> list[FilePath]:
        roots = [FilePath(r) for r in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if r]
        if self.base_dir is not None:
            roots += [self.base_dir, *self.base_dir.parents]
        return [*roots, ASSETS]

    def _under_roots(self, inner: str) -> FilePath | None:
        for root in self._roots():
            if (root / inner).exists():
                return root / inner
        return None

    def resolve(self, uri: str) -> FilePath | None:
        """The absolute local path of ``uri`` (None if its package is unknown); existence
        unchecked."""
        path = self._resolve(uri)
        return None if path is None else FilePath(os.path.abspath(path))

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


def _subdirs(base: FilePath) -> list[FilePath]:
    try:
        return [d for d in base.iterdir() if d.is_dir()]
    except OSError:
        return []
