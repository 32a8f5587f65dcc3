"""Entry point of the ``kineverse`` command: argument parsing and dispatch."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import KineverseError
from ._urdf import add_commands


def _demo_diffdrive(args: argparse.Namespace) -> int:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print(
            "kineverse demo diffdrive needs matplotlib: pip install 'kineverse[plot]'",
            file=sys.stderr,
        )
        return 2
    from ..demos import diffdrive

    summary = diffdrive.main(args.out, steps=args.steps, dt=args.dt)
    print(json.dumps(summary))
    print(f"wrote {summary['figure']}", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kineverse",
        description="Kineverse: articulation models as math (symbolic kinematics, "
        "augmented gradients, constraints).",
    )
    parser.add_argument("--version", action="version", version=f"kineverse {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    commands.required = True

    demo = commands.add_parser("demo", help="run a demonstration", description="Run a demo.")
    demos = demo.add_subparsers(dest="demo", metavar="DEMO")
    demos.required = True
    dd = demos.add_parser(
        "diffdrive",
        help="Fig. 4.11: a differential-drive base under six constant wheel commands",
        description="Integrate a differential-drive base (r = 0.05 m, L = 0.4 m) along the "
        "tangent of its pose for six constant wheel commands and plot the paths.",
    )
    dd.add_argument(
        "--out", default="diffdrive.png", help="PNG file to write (default: %(default)s)"
    )
    dd.add_argument(
        "--steps", type=int, default=100, help="steps per command (default: %(default)s)"
    )
    dd.add_argument("--dt", type=float, default=0.1, help="time step in s (default: %(default)s)")
    dd.set_defaults(run=_demo_diffdrive)
    add_commands(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except KineverseError as exc:
        print(f"kineverse: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
