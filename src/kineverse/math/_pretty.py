"""Readable text for expressions and gradients: ``ȧ − 2·b̈`` rather than CasADi's
``(a__velocity+(-2*b__acceleration))``."""

from __future__ import annotations

import re
import unicodedata
from typing import Any

from ._symbols import ORDER_NAMES, Symbol

__all__ = ["Gradient", "pretty"]

# A symbol's order as a combining mark over its last character: a, ȧ, ä, a⃛, a⃜.
_MARKS = ("", "\u0307", "\u0308", "\u20db", "\u20dc")
_SYMBOL = re.compile(r"([^\s()*/+,\[\]-]+)__(" + "|".join(ORDER_NAMES) + r")\b")
_NEGATED = re.compile(r"\+\(-([^()]*)\)")


def _symbol_text(dof: str, order: int) -> str:
    return unicodedata.normalize("NFC", dof + _MARKS[order])  # ȧ precomposed where it exists


def pretty(value: Any) -> str:
    """A readable rendering of an expression, symbol or number: symbols by their DoF name
    with dots for their order, ``·`` for products, ``−`` for subtraction."""
    if isinstance(value, Symbol):
        return _symbol_text(value.dof, value.order)
    text = str(value)
    text = _SYMBOL.sub(lambda m: _symbol_text(m.group(1), ORDER_NAMES.index(m.group(2))), text)
    text = _NEGATED.sub(r" − \1", text)
    text = text.replace("*", "·").replace("+", " + ")
    while text.startswith("(") and text.endswith(")") and _balanced(text[1:-1]):
        text = text[1:-1]
    return text


def _balanced(text: str) -> bool:
    depth = 0
    for c in text:
        depth += {"(": 1, ")": -1}.get(c, 0)
        if depth < 0:
            return False
    return depth == 0


class Gradient(dict[Any, Any]):
    """An augmented gradient ∇e: {next-order symbol: expression}, printed readably
    (``{ȧ: b·cos(a), ḃ: sin(a)}``)."""

    def __repr__(self) -> str:
        return "{" + ", ".join(f"{pretty(k)}: {pretty(v)}" for k, v in self.items()) + "}"

    __str__ = __repr__
