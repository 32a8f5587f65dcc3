"""Optional dependencies: one clear error naming the pip extra that provides them."""

from __future__ import annotations

import importlib.util

from .errors import MissingExtraError

__all__ = ["DIST", "install_hint", "require"]

DIST = "kineverse-framework"
"""The distribution name on PyPI (``kineverse`` there is the thesis author's later rewrite)."""


def install_hint(extra: str) -> str:
    """``pip install 'kineverse-framework[<extra>]'`` (or ``pip install -e '.[<extra>]'``)."""
    return f"pip install '{DIST}[{extra}]' (in a checkout: pip install -e '.[{extra}]')"


def require(what: str, extra: str, *modules: str) -> None:
    """Raise :class:`~kineverse.errors.MissingExtraError` unless every module imports.

    ``what`` names the feature (``"kineverse.geometry"``), ``extra`` the pip extra.
    """
    missing = [m for m in modules if not _available(m)]
    if missing:
        raise MissingExtraError(
            f"{what} needs {', '.join(missing)}, which is not installed: {install_hint(extra)}",
            extra=extra,
            modules=tuple(missing),
        )


def _available(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent missing, or blocked in sys.modules
        return False
