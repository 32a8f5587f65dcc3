"""Scripted disturbances: parts of the passive objects opened during a run, as the thesis'
author did by dragging them in the simulator's window."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._types import SimJoint, SimulationError

__all__ = ["Opening", "parse_opening", "random_openings", "resolve_part"]


@dataclass(frozen=True)
class Opening:
    """At sim time ``t`` [s], drive DoF ``part`` to ``q`` (m or rad) within ``ramp`` s."""

    part: str
    q: float
    t: float
    ramp: float = 0.5


_SPEC = re.compile(r"^(?P<part>[^=@\s]+)=(?P<q>[-+0-9.eE]+)@(?P<t>[-+0-9.eE]+)$")


def parse_opening(text: str) -> Opening:
    """``PART=Q@T`` → Opening(PART, Q, T) (PART is resolved against a scene later)."""
    m = _SPEC.match(text.strip())
    if m is None:
        raise SimulationError(
            f"opening {text!r} is not PART=Q@T (e.g. sink_area_trash_drawer_main=0.3@2)"
        )
    try:
        q, t = float(m["q"]), float(m["t"])
    except ValueError:
        raise SimulationError(f"opening {text!r}: Q and T must be numbers") from None
    if not (np.isfinite(q) and np.isfinite(t) and t >= 0):
        raise SimulationError(f"opening {text!r}: Q must be finite and T ≥ 0")
    return Opening(m["part"], q, t)


def resolve_part(name: str, parts: Sequence[SimJoint]) -> SimJoint:
    """One of the passive objects' DoF ``parts`` by its path or its joint's name (a
    trailing ``_joint`` may be left off)."""
    for j in parts:
        short = j.name.rsplit("/", 1)[-1]
        if name in (j.name, short) or f"{name}_joint" == short:
            return j
    names = sorted(j.name.rsplit("/", 1)[-1] for j in parts)
    more = " ..." if len(names) > 40 else ""
    raise SimulationError(f"no part {name!r} to open; parts: {', '.join(names[:40])}{more}")


def random_openings(
    parts: Sequence[SimJoint],
    n: int,
    *,
    seed: int,
    start: float = 2.0,
    interval: float = 20.0,
    fraction: tuple[float, float] = (0.4, 0.8),
) -> list[Opening]:
    """``n`` openings of distinct parts chosen with ``seed``, the first at ``start`` s, one
    every ``interval`` s, each to a uniform fraction of its range."""
    limited = [p for p in parts if p.lower is not None and p.upper is not None]
    if n > len(limited):
        raise SimulationError(f"{n} random openings asked, but only {len(limited)} parts")
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(limited), size=n, replace=False)
    out = []
    for k, i in enumerate(chosen):
        p = limited[int(i)]
        assert p.lower is not None and p.upper is not None
        q = p.lower + rng.uniform(*fraction) * (p.upper - p.lower)
        out.append(Opening(p.name, float(q), start + k * interval))
    return out
