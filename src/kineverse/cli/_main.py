"""Entry point of the ``kineverse`` command: argument parsing and dispatch."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from typing import TextIO

from .. import __version__
from .._extras import install_hint
from ..errors import KineverseError
from ._avoidance import add_demo as add_avoidance_demo
from ._estimate import add_commands as add_estimate_commands
from ._estimation_demo import add_demo as add_estimation_demo
from ._learn import add_commands as add_learn_commands
from ._network import add_commands as add_network_commands
from ._pushing import add_demo as add_pushing_demo
from ._ros2 import add_commands as add_ros2_commands
from ._secure import add_commands as add_secure_commands
from ._system import add_commands as add_system_commands
from ._tools import add_commands as add_tool_commands
from ._tracker import add_demo as add_tracker_demo
from ._urdf import add_commands
from ._view import add_commands as add_view_commands


def _missing(modules: tuple[str, ...]) -> list[str]:
    import importlib.util

    def absent(module: str) -> bool:
        try:
            return importlib.util.find_spec(module) is None
        except (ImportError, ValueError):  # a broken or blocked install
            return True

    return [m for m in modules if absent(m)]


def _run_demo(name: str, needs: tuple[str, ...], extras: str, **kwargs: object) -> int:
    """Run ``kineverse.demos.<name>.main(**kwargs)``, print its JSON summary."""
    missing = _missing(needs)
    if missing:
        print(
            f"kineverse demo {name} needs {', '.join(missing)}: {install_hint(extras)}",
            file=sys.stderr,
        )
        return 2
    import importlib

    summary = importlib.import_module(f"kineverse.demos.{name}").main(**kwargs)
    print(json.dumps(summary))
    print(f"wrote {summary['figure']}", file=sys.stderr)
    return 0


def _demo_diffdrive(args: argparse.Namespace) -> int:
    return _run_demo(
        "diffdrive", ("matplotlib",), "plot", out=args.out, steps=args.steps, dt=args.dt
    )


def _demo_lockbox(args: argparse.Namespace) -> int:
    record = ("mcap", "rosbags") if args.record else ()
    return _run_demo(
        "lockbox",
        ("daqp", "matplotlib", *record),
        "motion,plot,record" if record else "motion,plot",
        out=args.out,
        dt=args.dt,
        iterations=args.iterations,
        record=args.record,
    )


def _demo_gallery(args: argparse.Namespace) -> int:
    from ..demos import gallery

    summary = gallery.main(args.out, only=args.only)
    print(json.dumps(summary))
    failed = [n for n, r in summary["examples"].items() if not r["check"]]
    return 1 if failed else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kineverse",
        description="Kineverse: articulation models as math (symbolic kinematics, "
        "augmented gradients, constraints).",
        epilog="examples:\n"
        "  kineverse demo diffdrive --out diffdrive.png\n"
        "  kineverse demo lockbox --dt 0.19\n"
        "  kineverse inspect robot.urdf\n"
        "  kineverse fk robot.urdf --q elbow_joint=0.5 --json\n"
        "  kineverse serve --journal world.jsonl &\n"
        "  kineverse upload robot.urdf --base diff-drive && kineverse list\n"
        "run 'kineverse COMMAND --help' for a command's options",
        formatter_class=argparse.RawDescriptionHelpFormatter,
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
    lb = demos.add_parser(
        "lockbox",
        help="thesis §4.2.1: explore the locks from the goal a = 1.2 and open the box",
        description="Build the lockbox model, generate the goal set from a = 1.2 with the "
        "exploration algorithm, run the QP controller and plot positions and "
        "lock values over the iterations.",
    )
    lb.add_argument("--out", default="lockbox.png", help="PNG file to write (default: %(default)s)")
    lb.add_argument(
        "--dt",
        type=float,
        default=0.19,
        help="time step in s (default: %(default)s, as the thesis' code)",
    )
    lb.add_argument(
        "--iterations", type=int, default=200, help="iteration limit (default: %(default)s)"
    )
    lb.add_argument(
        "--record", default=None, metavar="FILE.mcap", help="also write an MCAP recording"
    )
    lb.set_defaults(run=_demo_lockbox)
    gal = demos.add_parser(
        "gallery",
        help="Table 4.1: one example per capability, pictures and the capability table",
        description="Build, check and draw every gallery example (the shipped models of "
        "kineverse.assets and example-robot-data's PR2) and write table_4_1.md.",
    )
    gal.add_argument("--out", default="gallery", help="output directory (default: %(default)s)")
    gal.add_argument(
        "--only",
        action="append",
        default=None,
        metavar="NAME",
        help="run only this example (repeatable)",
    )
    gal.set_defaults(run=_demo_gallery)
    add_pushing_demo(demos)
    add_avoidance_demo(demos)
    add_commands(commands)
    add_network_commands(commands)
    add_secure_commands(commands)
    add_tool_commands(commands)
    add_view_commands(commands)
    add_system_commands(commands, demos)
    add_learn_commands(commands)
    add_tracker_demo(demos)
    add_ros2_commands(commands)
    add_estimate_commands(commands)
    add_estimation_demo(demos)
    return parser


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    """A library warning as one line, like the commands' own (not Python's file:line and
    source line)."""
    print(f"kineverse: warning: {message}", file=sys.stderr if file is None else file)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if argv is None:  # the console script (tests calling main([...]) keep pytest's capture)
        import warnings

        warnings.showwarning = _show_warning
    try:
        return args.run(args)
    except KineverseError as exc:
        print(f"kineverse: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # `kineverse ... | head`: the reader left; not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
