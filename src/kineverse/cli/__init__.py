"""The ``kineverse`` command line."""

from ._main import main as main

__all__ = ["main"]
