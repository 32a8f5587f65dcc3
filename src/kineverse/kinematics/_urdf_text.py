"""Reading URDF documents and their numbers strictly: UTF-8 only, numbers in the XML Schema
``double`` form (no ``1_000``, ``0x1``, ``nan`` or ``infinity``), every failure a
:class:`~kineverse.errors.UrdfError` naming the element."""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path as FilePath

import numpy as np

from .. import math as km
from .._extras import install_hint
from ..errors import UrdfError

__all__ = ["floats", "is_file", "number", "origin", "read_urdf_text", "xml_text"]

# ASCII digits only (``\d`` would take '١٢' for 12) and XML's white space
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_XML_SPACE = " \t\r\n"
_DECLARATION = re.compile(r"""<\?xml[^>]*?encoding\s*=\s*["']([^"']*)["']""")
_FORMS: dict[int, re.Pattern[str]] = {}  # n numbers separated by white space
_EYE = np.eye(4)
_UTF8 = {"utf-8", "utf8", "us-ascii", "ascii"}  # ASCII is a subset of UTF-8


def floats(
    text: str | None, n: int, where: str, default: tuple[float, ...] | None = None
) -> tuple[float, ...]:
    """``n`` finite numbers separated by white space (``default`` if ``text`` is None)."""
    if text is None:
        if default is None:
            raise UrdfError(f"{where}: missing", element=where)
        return default
    form = _FORMS.get(n)
    if form is None:
        num, space = _NUMBER.pattern, "[ \t\r\n]"
        form = _FORMS[n] = re.compile(f"{space}*{num}(?:{space}+{num}){{{n - 1}}}{space}*")
    if form.fullmatch(text):  # one match for all n numbers (a URDF has ~8 lists per link)
        values = tuple(map(float, text.split()))
        if all(map(math.isfinite, values)):
            return values
    raise UrdfError(f"{where}: {text[:80]!r} is not {n} finite number(s)", element=where)


def number(el: ET.Element | None, attr: str, where: str) -> float | None:
    """The number in attribute ``attr`` of ``el``, None if there is none."""
    text = None if el is None else el.get(attr)
    if text is None:
        return None
    if _NUMBER.fullmatch(text.strip(_XML_SPACE)):
        value = float(text)
        if math.isfinite(value):
            return value
    return floats(text, 1, f"{where} {attr}")[0]  # raises, naming the element


def origin(el: ET.Element | None, where: str) -> np.ndarray:
    """The transform of an ``<origin xyz rpy>`` element (identity if absent)."""
    if el is None:
        return _EYE.copy()
    xyz = floats(el.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
    rpy = floats(el.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
    return np.asarray(km.translation(*xyz) @ km.rpy(*rpy))


def is_file(path: FilePath) -> bool:
    """``path.is_file()``, False for names the OS refuses (too long, NUL bytes)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def xml_text(data: str | bytes, where: str = "document") -> str:
    """The text of a URDF document: UTF-8 (a BOM is dropped); any other encoding, declared
    or found, is a UrdfError saying how to convert it."""
    if isinstance(data, (bytes, bytearray)):
        raw = bytes(data)
        if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
            raise UrdfError(
                f"{where}: the document is UTF-16; URDF is read as UTF-8 "
                "(convert it: iconv -f UTF-16 -t UTF-8)",
                element="document",
            )
        try:
            data = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = raw.count(b"\n", 0, exc.start) + 1
            raise UrdfError(
                f"{where}: not UTF-8 (byte {raw[exc.start]:#04x} at line {line}); URDF is "
                "read as UTF-8 (convert it, e.g. iconv -f ISO-8859-1 -t UTF-8)",
                element="document",
            ) from None
    text = data.lstrip("\ufeff")
    declared = _DECLARATION.match(text.lstrip())
    if declared and declared.group(1).lower() not in _UTF8:
        raise UrdfError(
            f"{where}: the XML declaration says encoding={declared.group(1)!r}; URDF is read "
            'as UTF-8 (convert the file and write encoding="UTF-8")',
            element="document",
        )
    return text


def read_urdf_text(
    source: str | os.PathLike[str], xacro_args: Mapping[str, str] | None = None
) -> tuple[str, FilePath | None]:
    """The URDF text of a file, a xacro file or a string, and the file's directory;
    ``xacro_args`` {name: value} are a xacro file's ``<xacro:arg>`` values (``name:=value``
    of the xacro command line)."""
    xacro = None
    if not (isinstance(source, str) and source.lstrip("\ufeff \t\r\n").startswith("<")):
        xacro = FilePath(source)
        if not is_file(xacro):
            raise UrdfError(f"no such URDF file: {str(xacro)[:200]}", element="document")
    if xacro_args and (xacro is None or not _is_xacro(xacro)):
        where = "a URDF string" if xacro is None else str(xacro)
        raise UrdfError(
            f"xacro arguments {', '.join(xacro_args)} given, but {where} is not a xacro file "
            "(*.xacro)",
            element="document",
        )
    if xacro is None:
        return xml_text(str(source)), None
    path = xacro
    if _is_xacro(path):
        try:
            from xacrodoc import XacroDoc
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise UrdfError(
                f"reading xacro files needs xacrodoc: {install_hint('urdf')}",
                element="document",
            ) from exc
        try:
            doc = XacroDoc.from_file(str(path), subargs=dict(xacro_args or {}))
            return xml_text(doc.to_urdf_string(), str(path)), path.parent
        except UrdfError:
            raise
        except Exception as exc:
            raise UrdfError(f"xacro {path}: {exc}", element="document") from exc
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UrdfError(f"cannot read {path}: {exc}", element="document") from None
    return xml_text(data, str(path)), path.parent


def _is_xacro(path: FilePath) -> bool:
    return path.suffix == ".xacro" or path.name.endswith(".urdf.xacro")
