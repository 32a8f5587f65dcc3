"""A cached npm folder for peers written in JavaScript (Foxglove's MCAP and ROS 2
libraries), like :mod:`_peer_venv` for Python: installed once per package list under
``KINEVERSE_PEER_NPM`` (default ``~/.cache/kineverse/peer-npm``) with the machine's
Node.js and npm, guarded by a file lock; a stamp file marks it complete."""

from __future__ import annotations

import hashlib
import os
import pathlib
import shutil
import subprocess
from collections.abc import Sequence

from _peer_venv import build_once


def npm_root() -> pathlib.Path:
    default = pathlib.Path.home() / ".cache" / "kineverse" / "peer-npm"
    return pathlib.Path(os.environ.get("KINEVERSE_PEER_NPM", default))


def have_node() -> bool:
    return shutil.which("node") is not None and shutil.which("npm") is not None


def peer_folder(name: str, packages: Sequence[str], *, timeout: float = 600.0) -> pathlib.Path:
    """A folder whose ``node_modules`` holds ``packages`` (exact versions; installed on
    first use). Scripts run from it find them.

    Raises:
        subprocess.CalledProcessError / subprocess.TimeoutExpired: npm failed.
    """
    key = hashlib.sha256("\n".join(packages).encode()).hexdigest()[:10]
    folder = npm_root() / f"{name}-{key}"

    def build() -> None:
        folder.mkdir()
        (folder / "package.json").write_text('{"private": true, "type": "module"}\n')
        subprocess.run(
            ["npm", "install", "--no-audit", "--no-fund", "--silent", *packages],
            cwd=folder,
            check=True,
            capture_output=True,
            timeout=timeout,
        )

    build_once(folder, build, "\n".join(packages) + "\n")
    return folder
