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
from collections.abc import Sequence


def peer_root() -> pathlib.Path:
    default = pathlib.Path.home() / ".cache" / "kineverse" / "peer-venvs"
    return pathlib.Path(os.environ.get("KINEVERSE_PEER_VENVS", default))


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
    stamp = venv / ".kineverse-complete"
    if stamp.exists():
        return python
    venv.parent.mkdir(parents=True, exist_ok=True)
    with open(venv.parent / f".{venv.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if stamp.exists():
            return python
        if venv.exists():
            shutil.rmtree(venv)  # a half-built venv of an interrupted run
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=timeout)
        subprocess.run(
            [str(python), "-m", "pip", "install", "--quiet", *requirements],
            check=True,
            capture_output=True,
            timeout=timeout,
        )
        stamp.write_text("\n".join(requirements) + "\n")
    return python
