"""``kineverse save`` and ``kineverse load``: a server's operations to a file and back,
also as a renamed copy under a prefix."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path as FilePath
from typing import Any

from ..errors import KineverseError, SerializationError
from ._network import _Client, _connection
from ._urdf import kind_hint


def run_save(args: argparse.Namespace) -> int:
    with _Client(args) as client:
        request = {"paths": args.path} if args.path else {}
        doc = client.query(client.keys.history, request)["model"]
    try:
        FilePath(args.file).write_text(json.dumps(doc))
    except OSError as exc:
        raise KineverseError(f"cannot write {args.file}: {exc.strerror or exc}") from None
    print(f"kineverse: saved {len(doc['operations'])} operations to {args.file}", file=sys.stderr)
    return 0


def run_load(args: argparse.Namespace) -> int:
    from ..model import Append, Model, prefix_document, read_json

    try:
        raw = FilePath(args.file).read_bytes()
    except OSError as exc:
        raise KineverseError(f"cannot read {args.file}: {exc}") from None
    if args.keep and not args.prefix:
        raise KineverseError("--keep only applies with --prefix NAME")
    try:
        doc = read_json(raw)  # typed errors, also for nesting
        if args.prefix:
            doc = prefix_document(doc, args.prefix, keep=args.keep or ["world"])
        local = Model.load(doc)  # validates (types, sequence) before anything is sent
    except SerializationError as exc:
        head = raw[:200]
        json_model = head.lstrip().startswith(b"{") and b'"part"' not in head
        hint = "" if json_model else kind_hint(head)  # (JSON: its own message says enough)
        raise KineverseError(f"{args.file} is not a saved model: {exc}{hint}") from None
    with _Client(args) as client:
        if args.prefix and client.has(args.prefix):
            raise KineverseError(
                f"the server already has {args.prefix}: load under another --prefix"
            )
        server = Model.load(client.query(client.keys.history, {})["model"])
        existing = dict(server.operations)
        changes, reused = [], []
        for tag, op in local.operations:
            if tag not in existing:
                changes.append(Append(tag, op))
            elif _same_operation(existing[tag], op):
                reused.append(tag)  # e.g. the 'create world' both share
            else:
                raise KineverseError(
                    f"the server already has an operation tagged {tag!r} that differs from "
                    f"the one in {args.file}; remove it there first or load the file under a "
                    f"prefix (--prefix NAME)"
                )
        version = client.submit(changes) if changes else client.version
    summary = {"operations": len(changes), "reused": reused, "version": version}
    print(json.dumps(summary), flush=True)
    return 0


def _same_operation(a: Any, b: Any) -> bool:
    """Equal when both encode to the same document (types, parameters, expressions)."""
    from ..model import DEFAULT_REGISTRY, save_sequence

    def encoded(op: Any) -> str:
        return json.dumps(save_sequence([("t", op)], DEFAULT_REGISTRY), sort_keys=True)

    return type(a) is type(b) and encoded(a) == encoded(b)


def add_saved_commands(commands: Any) -> None:
    save = commands.add_parser(
        "save",
        help="save the server's operations to a file",
        description="Write the server's operation sequence (or only what --path values "
        "depend on) as a kineverse.model JSON document.",
    )
    save.add_argument("file", help="JSON file to write")
    save.add_argument(
        "--path", action="append", default=None, help="save what this path needs (repeatable)"
    )
    _connection(save)
    save.set_defaults(run=run_save)

    load = commands.add_parser(
        "load",
        help="append a saved model's operations to a server",
        description="Validate a kineverse.model document locally, then submit its "
        "operations as one atomic batch. Operations the server already has (identical, "
        "same tag) are reused. With --prefix every path, joint variable and tag moves "
        "under PREFIX (fetch/joints/x -> PREFIX/fetch/joints/x), except the --keep paths, "
        "so a second copy of a saved robot can join the same world.",
    )
    load.add_argument("file", help="a file written by 'kineverse save' or Model.save()")
    load.add_argument(
        "--prefix",
        default=None,
        help="load a renamed copy under this path (e.g. robot2)",
    )
    load.add_argument(
        "--keep",
        action="append",
        default=None,
        metavar="PATH",
        help="with --prefix: a path that is shared, not renamed (repeatable; default: world)",
    )
    _connection(load)
    load.set_defaults(run=run_load)
