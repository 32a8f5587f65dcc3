"""``kineverse show PATH``: one model value, readable, as JSON, or numeric at a configuration."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..model import Path
from ._network import _Client, _connection


class View:
    """Renders model values: expressions as formulas (``km.pretty``) or, with an assignment,
    as numbers (symbols not assigned are 0); nesting cut at ``depth``, text at ``width``."""

    def __init__(self, q: dict[km.Symbol, float] | None, depth: int, width: int) -> None:
        self.q, self.depth, self.width = q, depth, width

    def expr(self, e: km.Expr) -> Any:
        if self.q is None:
            text = km.pretty(e)
            if len(text) > self.width:
                text = f"{text[: self.width]}… ({len(text)} characters; --width to see more)"
            return text
        values = {s: self.q.get(s, 0.0) for s in km.free_symbols(e)}
        number = np.asarray(km.subs(e, values), dtype=float) if values else np.asarray(e)
        if number.size == 1:
            return float(number.reshape(-1)[0]) + 0.0  # (1, 1): no float() of 2-D arrays
        return (np.round(number, 12) + 0.0).tolist()

    def plain(self, value: Any, level: int = 0) -> Any:
        """JSON-ready: dataclasses as {"type": ..., fields}, paths and symbols as text."""
        if level > self.depth:
            return "…"
        if isinstance(value, km.Expr):
            return self.expr(value)
        if isinstance(value, km.Symbol):
            return km.pretty(value)
        if isinstance(value, Path):
            return str(value)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            fields = {
                f.name: self.plain(getattr(value, f.name), level + 1)
                for f in dataclasses.fields(value)
            }
            return {"type": type(value).__name__, **fields}
        if isinstance(value, dict):
            return {str(k): self.plain(v, level + 1) for k, v in value.items()}
        if isinstance(value, np.ndarray):
            return (np.round(value.astype(float), 12) + 0.0).tolist()
        if isinstance(value, (list, tuple)):
            return [self.plain(v, level + 1) for v in value]
        if value is None or isinstance(value, (bool, int, float, str)):
            return value
        return str(value)

    def text(self, value: Any, indent: int = 0) -> str:
        """Readable multi-line text of :meth:`plain`'s result."""
        pad = "  " * indent
        if isinstance(value, dict):
            head = value.get("type", "")
            items = [(k, v) for k, v in value.items() if k != "type" or not head]
            body = "\n".join(f"{pad}  {k}: {self.text(v, indent + 1)}" for k, v in items)
            return f"{head}\n{body}" if head else ("{}" if not items else "\n" + body)
        if isinstance(value, list) and value and isinstance(value[0], list):
            return "\n" + "\n".join(f"{pad}  {row}" for row in value)
        return str(value)


def _configuration(items: list[str]) -> dict[km.Symbol, float]:
    out: dict[km.Symbol, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            if not sep or not name:
                raise ValueError
            symbol = km.symbol_from_name(name) if "__" in name else km.Position(name)
            out[symbol] = float(value)
        except (ValueError, KineverseError):
            raise KineverseError(
                f"--q expects DOF=VALUE (a DoF path such as fetch/joints/torso_lift_joint, "
                f"or a symbol name such as base/x__velocity), got {item!r}"
            ) from None
    return out


def _free_symbols(value: Any, found: set[km.Symbol]) -> set[km.Symbol]:
    """Every symbol of the expressions in a model value (dataclasses, dicts, sequences)."""
    if isinstance(value, km.Expr):
        found |= km.free_symbols(value)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            _free_symbols(getattr(value, f.name), found)
    elif isinstance(value, dict):
        for v in value.values():
            _free_symbols(v, found)
    elif isinstance(value, (list, tuple)):
        for v in value:
            _free_symbols(v, found)
    return found


def _resolve(q: dict[km.Symbol, float], value: Any, path: str) -> dict[km.Symbol, float]:
    """--q names as the value's symbols: exact DoF paths, or the end of one (``elbow`` for
    ``bot/joints/elbow``, ``base/x``) where exactly one DoF of the value ends with it. A
    name the value does not depend on is reported on standard error, not silently unused."""
    symbols = _free_symbols(value, set())
    out: dict[km.Symbol, float] = {}
    for symbol, number in q.items():
        matches = [symbol] if symbol in symbols else []
        if not matches:  # elbow for bot/joints/elbow, base/x for fetch/joints/base/x
            matches = [
                s for s in symbols if s.order == symbol.order and s.dof.endswith(f"/{symbol.dof}")
            ]
        if len(matches) > 1:
            names = ", ".join(sorted(s.dof for s in matches))
            raise KineverseError(f"--q {symbol.dof}: ambiguous in {path} ({names}); give the path")
        if matches:
            out[matches[0]] = number
            continue
        dofs = sorted(s.dof for s in symbols if s.order == 0)
        listed = ", ".join(dofs[:12]) + (f", … ({len(dofs)} in all)" if len(dofs) > 12 else "")
        print(
            f"kineverse: warning: --q {symbol.dof}: the value at {path} does not depend on it "
            f"(its DoFs: {listed or 'none'})",
            file=sys.stderr,
        )
    return out


def run_show(args: argparse.Namespace) -> int:
    args.root = args.path
    q = _configuration(args.q) if args.q else None  # malformed --q: before connecting
    with _Client(args) as client:
        if not client.has(args.path):
            raise KineverseError(f"the server's model has nothing at {args.path!r}")
        value = client.get(args.path)
    view = View(None if q is None else _resolve(q, value, args.path), args.depth, args.width)
    plain = view.plain(value)
    print(json.dumps(plain) if args.json else view.text(plain))
    return 0


def add_show_command(commands: Any) -> None:
    show = commands.add_parser(
        "show",
        help="print one model value",
        description="Print the value at PATH: expressions as formulas, or as numbers at a "
        "configuration given with --q (DoFs not given are 0).",
    )
    show.add_argument("path", help="model path, e.g. pr2/joints/torso_lift_joint")
    show.add_argument("--json", action="store_true", help="print JSON")
    show.add_argument(
        "--q",
        nargs="+",
        action="extend",
        default=[],
        metavar="DOF=VALUE",
        help="evaluate expressions at these DoF values (DoF paths, e.g. bot/joints/elbow=0.5, "
        "or a joint's own name, elbow=0.5, where that is unambiguous)",
    )
    show.add_argument("--depth", type=int, default=6, help="nesting levels shown (default: 6)")
    show.add_argument(
        "--width", type=int, default=300, help="characters per formula (default: 300)"
    )
    _connection(show)
    show.set_defaults(run=run_show)
