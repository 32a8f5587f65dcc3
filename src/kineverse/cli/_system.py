"""The full kitchen system's commands: ``kineverse sim``, ``track``, ``tidy`` and
``kineverse demo kitchen``."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from typing import Any

from ..errors import KineverseError
from ._network import _connection, _session


def _assignments(items: list[str] | None, what: str) -> dict[str, float]:
    out = {}
    for item in items or ():
        name, _, value = item.partition("=")
        try:
            out[name] = float(value)
        except ValueError:
            raise KineverseError(f"{what} {item!r} is not NAME=VALUE") from None
    return out


def _stop_on_signal(stop: Any) -> None:
    """Call ``stop()`` on SIGTERM or SIGINT (from the main thread only)."""
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: stop())


def run_sim(args: argparse.Namespace) -> int:
    from ..sim import SimulatorNode, parse_opening

    openings = [parse_opening(o) for o in args.open or ()]
    session = _session(args)
    try:
        node = SimulatorNode(
            session,
            args.world,
            robot=args.robot,
            objects=args.object,
            camera=args.camera,
            alpha=args.noise,
            rate=args.rate,
            observation_rate=args.observation_rate,
            realtime_factor=args.realtime_factor,
            openings=openings,
            random=args.random_openings,
            seed=args.seed,
            opening_interval=args.opening_interval,
            start=_assignments(args.start, "--start"),
            timeout=args.timeout,
            damping=args.damping,
            part_mass=args.part_mass,
        )
    except BaseException:
        session.close()
        raise
    _stop_on_signal(node.stop)
    print(
        f"kineverse: simulating {args.robot} with {', '.join(map(str, node.passive))} "
        f"(camera {node.camera}, α = {args.noise:g}); commands on "
        f"{node.keys.commands(str(node.robot))}, observations on {node.keys.observations}",
        file=sys.stderr,
        flush=True,
    )
    for o in node.openings:
        print(f"kineverse: will open {o.part} to {o.q:g} at t = {o.t:g} s", file=sys.stderr)
    try:
        summary = node.run(args.duration)
    finally:
        node.close()
        session.close()
    print(json.dumps(summary), flush=True)
    return 0


def _add_sim(commands: Any) -> None:
    p = commands.add_parser(
        "sim",
        help="simulate the served robot and objects in MuJoCo (physics, observations)",
        description="Build a MuJoCo scene from the server's models: the robot velocity-"
        "controlled (base moved kinematically from its commands), every other articulated "
        "object passive (damped joints within their limits, moved only by contact). "
        "Publishes the robot's joint states, the passive objects' true configuration and "
        "noisy pose observations of their links in the camera's view cone "
        "(σ = 2^(α·d) − 1); takes velocity commands. Stops on Ctrl-C, SIGTERM or --duration.",
        epilog="example:\n"
        "  kineverse sim --robot pr2 --noise 0.01 --open sink_area_trash_drawer_main=0.3@5\n"
        "keys: kineverse/<world>/{joint_states,observations,sim/truth,commands/<robot>}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--robot", required=True, help="model path of the robot (e.g. pr2)")
    p.add_argument(
        "--object",
        action="append",
        default=None,
        help="simulate only these objects besides the robot (repeatable; default: all)",
    )
    p.add_argument(
        "--camera", default=None, help="camera link (default: head_mount_link or head_camera_link)"
    )
    p.add_argument(
        "--noise",
        type=float,
        default=0.01,
        metavar="ALPHA",
        help="observation noise factor α of σ = 2^(α·d) − 1 (default: %(default)s)",
    )
    p.add_argument(
        "--rate",
        type=float,
        default=50.0,
        help="joint-state rate [Hz, sim time] (default: %(default)s)",
    )
    p.add_argument(
        "--observation-rate",
        type=float,
        default=30.0,
        help="observation rate [Hz, sim time] (default: %(default)s)",
    )
    p.add_argument(
        "--realtime-factor",
        type=float,
        default=1.0,
        help="sim time per wall time; 0 = as fast as possible (default: %(default)s)",
    )
    p.add_argument(
        "--open",
        action="append",
        default=None,
        metavar="PART=Q@T",
        help="open PART (joint name or path) to Q at sim time T [s] (repeatable)",
    )
    p.add_argument(
        "--random-openings",
        type=int,
        default=0,
        metavar="N",
        help="open N random parts, one every --opening-interval s",
    )
    p.add_argument("--opening-interval", type=float, default=20.0, help="s (default: 20)")
    p.add_argument("--seed", type=int, default=0, help="noise and openings seed (default: 0)")
    p.add_argument(
        "--start",
        action="append",
        default=None,
        metavar="DOF=Q",
        help="start position of a DoF (repeatable)",
    )
    p.add_argument("--duration", type=float, default=None, help="sim seconds, then stop")
    p.add_argument(
        "--damping",
        type=float,
        default=20.0,
        help="passive joints' damping [N·s/m, N·m·s/rad] (default: %(default)s)",
    )
    p.add_argument(
        "--part-mass",
        type=float,
        default=2.0,
        help="mass of passive links without inertia [kg] (default: %(default)s)",
    )
    _connection(p)
    p.set_defaults(run=run_sim, timeout=10.0)


def add_commands(commands: Any, demos: Any) -> None:
    """Register ``sim``, ``track``, ``tidy`` and ``demo kitchen``."""
    _add_sim(commands)
