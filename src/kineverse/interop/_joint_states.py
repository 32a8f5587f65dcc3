"""Joint-state messages of the frame publisher's stream (``kineverse/<world>/joint_states``)
as the tools read them: {"v": 2, "name": [...], "position": [...], "source"?: id}; they are
built by :func:`kineverse.network.joint_state_message`."""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import Any

from .. import math as km
from ..errors import SymbolError
from ..math._symbols import known_symbol

__all__ = ["read_joint_state"]


def read_joint_state(
    payload: bytes, symbols: Iterable[km.Symbol], *, ignore_source: str | None = None
) -> dict[km.Symbol, float]:
    """{symbol: position} of a joint-state message; names may be symbol names, joint
    paths or the short names of ``symbols``. Malformed messages and own messages
    (``source == ignore_source``) give {}; unknown names are skipped."""
    try:
        doc = json.loads(payload)
        if ignore_source is not None and doc.get("source") == ignore_source:
            return {}
        pairs = list(zip(doc["name"], doc["position"], strict=True))
    except Exception:
        return {}  # the frame publisher warns about malformed messages
    by_short = {s.dof.rsplit("/", 1)[-1]: s for s in symbols}
    values: dict[km.Symbol, float] = {}
    for name, value in pairs:
        symbol = _symbol(str(name), by_short)
        if symbol is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
            values[symbol] = float(value)
    return values


def _symbol(name: str, by_short: dict[str, km.Symbol]) -> Any:
    try:
        if "__" in name:  # a symbol no model of this process has is of no use, and
            return known_symbol(name)  # made from a peer's names it would stay forever
        found = by_short.get(name)  # (a symbol has no truth value: no `or` here)
        return found if found is not None else known_symbol(f"{name}__position")
    except SymbolError:
        return None
