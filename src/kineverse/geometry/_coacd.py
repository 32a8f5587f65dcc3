"""CoACD (approximate convex decomposition) in a child process that can be stopped."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import GeometryError

__all__ = ["COACD_SETTINGS", "TimedOut", "run_coacd"]

#: CoACD's settings: concavity threshold 0.02, no remeshing (keeps thin walls thin) and a
#: smaller tree search than CoACD's default (the IAI kitchen's 0.6 m drawer: 32 parts in
#: 13 s, distance error p99 0.18 mm; with threshold 0.05: 11 parts, p99 6.8 mm).
COACD_SETTINGS = {
    "threshold": 0.02,
    "preprocess_mode": "off",
    "mcts_iterations": 60,
    "mcts_nodes": 10,
    "resolution": 1000,
    "seed": 0,
}


class TimedOut(GeometryError):
    """CoACD did not finish within ``seconds``."""

    def __init__(self, message: str, seconds: float) -> None:
        super().__init__(message)
        self.seconds = seconds


def _coacd_parts(vertices: np.ndarray, faces: np.ndarray, settings: dict) -> list[np.ndarray]:
    """CoACD's convex parts' vertices (run in a child process: CoACD can crash on
    non-manifold input, which must not take the caller's process down)."""
    import coacd

    coacd.set_log_level("error")
    found = coacd.run_coacd(coacd.Mesh(vertices, faces), **settings)
    return [np.asarray(points, dtype=float) for points, _ in found]


def _child(connection: Any, vertices: np.ndarray, faces: np.ndarray, settings: dict) -> None:
    try:
        connection.send(("ok", _coacd_parts(vertices, faces, settings)))
    except Exception as exc:  # CoACD raises plain RuntimeErrors
        connection.send(("error", str(exc)))
    finally:
        connection.close()


def _in_child(
    vertices: np.ndarray, faces: np.ndarray, settings: dict, timeout: float | None
) -> list[np.ndarray]:
    """CoACD in a forked child process (spawn would import the caller's main script
    again), killed after ``timeout`` seconds."""
    import multiprocessing

    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(  # type: ignore[attr-defined]
        target=_child, args=(send, vertices, faces, settings), daemon=True
    )
    child.start()
    send.close()
    try:
        if not receive.poll(timeout):
            raise TimeoutError
        kind, value = receive.recv()
    except EOFError:
        raise RuntimeError("CoACD crashed") from None
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        receive.close()
    if kind != "ok":
        raise RuntimeError(value)
    return value


def run_coacd(
    vertices: np.ndarray, faces: np.ndarray, name: str, timeout: float | None = None
) -> list[np.ndarray]:
    """CoACD with :data:`COACD_SETTINGS`; if it fails or crashes, once more with its
    manifold preprocessing (remeshing) switched on; ``timeout`` [s] for both together."""
    import time

    args = (np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64))
    problems = []
    found: list[np.ndarray] = []
    end = None if timeout is None else time.monotonic() + timeout
    for settings in (COACD_SETTINGS, {**COACD_SETTINGS, "preprocess_mode": "on"}):
        left = None if end is None else max(end - time.monotonic(), 0.0)
        try:
            found = _in_child(*args, settings, left)
            break
        except TimeoutError:
            assert timeout is not None
            raise TimedOut(
                f"convex decomposition of {name} took longer than {timeout:g} s; "
                "give it more time (MeshCache(timeout=...)) or use the BVH",
                timeout,
            ) from None
        except RuntimeError as exc:
            problems.append(f"{exc} (preprocess {settings['preprocess_mode']})")
    else:
        raise GeometryError(f"convex decomposition of {name} failed: {'; '.join(problems)}")
    parts = [
        p for p in found if len(p) >= 4 and np.linalg.matrix_rank(p - p.mean(0), tol=1e-9) == 3
    ]
    if not parts:
        raise GeometryError(f"convex decomposition of {name} gave no solid part")
    return parts
