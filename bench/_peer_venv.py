"""Cached virtual environments for peers that must not share the project's environment
(kv_lite, whose distribution is also named ``kineverse``; the unofficial ROS 2 wheels).

A venv is created once per name and requirement list under ``KINEVERSE_PEER_VENVS``
(default ``~/.cache/kineverse/peer-venvs``), guarded by a file lock so parallel runs
build it once; a stamp file marks it complete. Used by the benchmarks and the tests.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import pathlib
import shutil
import subprocess
import sys
from collections.abc import Callable, Sequence


def peer_root() -> pathlib.Path:
    default = pathlib.Path.home() / ".cache" / "kineverse" / "peer-venvs"
    return pathlib.Path(os.environ.get("KINEVERSE_PEER_VENVS", default))


def build_once(folder: pathlib.Path, build: Callable[[], None], stamp_text: str) -> None:
    """Run ``build()`` to fill ``folder`` unless a stamp file says it is complete; under a
    file lock (parallel runs build it once), from scratch after an interrupted build."""
    stamp = folder / ".kineverse-complete"
    if stamp.exists():
        return
    folder.parent.mkdir(parents=True, exist_ok=True)
    with open(folder.parent / f".{folder.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if stamp.exists():
            return
        if folder.exists():
            shutil.rmtree(folder)  # half-built by an interrupted run
        build()
        stamp.write_text(stamp_text)


def peer_python(
    name: str,
    requirements: Sequence[str],
    *,
    venv: pathlib.Path | None = None,
    timeout: float = 900.0,
) -> pathlib.Path:
    """The Python of a venv holding ``requirements`` (created and cached on first use).

    Raises:
        subprocess.CalledProcessError / subprocess.TimeoutExpired: pip failed.
    """
    if venv is None:
        key = hashlib.sha256("\n".join(requirements).encode()).hexdigest()[:10]
        venv = peer_root() / f"{name}-{key}"
    python = venv / "bin" / "python"

    def build() -> None:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=timeout)
        subprocess.run(
            [str(python), "-m", "pip", "install", "--quiet", *requirements],
            check=True,
            capture_output=True,
            timeout=timeout,
        )

    build_once(venv, build, "\n".join(requirements) + "\n")
    return python
