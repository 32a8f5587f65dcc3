"""``kineverse show PATH``: one model value, readable, as JSON, or numeric at a configuration."""

from __future__ import annotations

import argparse
import dataclasses
import json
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


def run_show(args: argparse.Namespace) -> int:
    args.root = args.path
    with _Client(args) as client:
        if not client.has(args.path):
            raise KineverseError(f"the server's model has nothing at {args.path!r}")
        value = client.get(args.path)
    view = View(_configuration(args.q) if args.q else None, args.depth, args.width)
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
        help="evaluate expressions at these DoF values (paths, e.g. bot/joints/elbow=0.5)",
    )
    show.add_argument("--depth", type=int, default=6, help="nesting levels shown (default: 6)")
    show.add_argument(
        "--width", type=int, default=300, help="characters per formula (default: 300)"
    )
    _connection(show)
    show.set_defaults(run=run_show)
