"""``kineverse learn``: learn the articulation of observed objects the server has no model
of, and upload it."""

from __future__ import annotations

import argparse
from typing import Any

from ._network import _connection


def run_learn(args: argparse.Namespace) -> int:
    from ..apps import LearnerNode
    from ._system import _node, _serve_until_stopped

    session, node = _node(
        args,
        lambda session: LearnerNode(
            session, args.world, objects=args.object, shapes=args.shapes,
            min_observations=args.min_observations, min_motion=args.min_motion,
            min_rotation=args.min_rotation, rest=args.rest, timeout=args.timeout,
            report=print_event,
        ),
    )  # fmt: skip
    what = (
        f"learning {' '.join(args.object) if args.object else 'every unknown observed object'}"
        f" from {node.keys.observations}; models uploaded to the server"
    )
    return _serve_until_stopped(node, session, what)


def print_event(event: dict[str, Any]) -> None:
    import json
    import sys

    print(f"kineverse: {json.dumps(event)}", file=sys.stderr, flush=True)


def add_commands(commands: Any) -> None:
    """Register ``kineverse learn``."""
    p = commands.add_parser(
        "learn",
        help="learn the articulation of observed objects the server has no model of",
        description="Watch the pose observations (kineverse/<world>/observations) for links "
        "of objects the server has no model of. Once a part of such an object has moved and "
        "come to rest, estimate the object's articulation (kineverse.estimation: fixed, "
        "prismatic, revolute, screw per pair of parts, structure as a spanning tree), write "
        "it as operations under the object's path (joints at 0 where their part was first "
        "seen, positive where it moved; limits = the observed range; the root fixed where "
        "it was seen) and upload it. Events on kineverse/<world>/learn/status. Stops on "
        "Ctrl-C or SIGTERM.",
        epilog="example:\n  kineverse learn --object cabinet --shapes cabinet.urdf",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--object",
        action="append",
        default=None,
        metavar="NAME",
        help="learn only these objects (repeatable; default: every unknown one)",
    )
    p.add_argument(
        "--shapes",
        default=None,
        metavar="URDF",
        help="give the learned links the shapes of this URDF's links of the same "
        "name (its joints are not read); default: no geometry",
    )
    p.add_argument(
        "--min-observations",
        type=int,
        default=30,
        help="observations of the parts together before estimating (default: 30)",
    )
    p.add_argument(
        "--min-motion",
        type=float,
        default=0.05,
        help="m a prismatic part must have moved (default: 0.05)",
    )
    p.add_argument(
        "--min-rotation",
        type=float,
        default=0.15,
        help="rad a revolute or screw part must have turned (default: 0.15)",
    )
    p.add_argument(
        "--rest",
        type=float,
        default=1.0,
        help="s of sim time a moved part must have rested (default: 1)",
    )
    _connection(p)
    p.set_defaults(run=run_learn, timeout=10.0)
