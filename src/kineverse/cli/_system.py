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
from ._kitchen import ROBOTS, add_demo
from ._network import _check_listening, _connection


def _node(
    args: argparse.Namespace, build: Any, fatal: tuple[type[BaseException], ...] = ()
) -> tuple[Any, Any]:
    """A session and ``build(session)``, retried until ``--timeout`` while the server is
    not there yet (a node restarted during a server restart waits for it); ``fatal``
    errors (a setup that waiting cannot fix) are raised at once."""
    import time

    from ..network import open_session

    deadline = time.monotonic() + args.timeout
    if args.config:
        session = open_session(config_file=args.config)
    else:
        _check_listening(args.connect, grace=args.timeout)
        session = open_session(connect=[args.connect])
    while True:
        try:
            return session, build(session)
        except fatal:
            session.close()
            raise
        except KineverseError as exc:
            if time.monotonic() > deadline:
                session.close()
                raise
            print(f"kineverse: waiting for the server ({exc})", file=sys.stderr, flush=True)
            time.sleep(0.5)
        except BaseException:
            session.close()
            raise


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
    from ..sim import SimulatorNode, local_model, parse_local_object, parse_opening
    from ..sim._types import SetupError
    from ._urdf import _packages

    openings = [parse_opening(o) for o in args.open or ()]
    local = [parse_local_object(o) for o in args.local_object or ()]
    packages = _packages(args.package)
    session, node = _node(
        args,
        lambda session: SimulatorNode(
            session,
            args.world,
            robot=args.robot,
            objects=args.object,
            camera=args.camera,
            alpha=args.noise,
            rate=args.rate,
            observation_rate=args.observation_rate,
            realtime_factor=args.realtime_factor,
            max_lag=None if args.max_lag < 0 else args.max_lag,
            openings=openings,
            random=args.random_openings,
            seed=args.seed,
            opening_interval=args.opening_interval,
            start=_assignments(args.start, "--start"),
            timeout=args.timeout,
            damping=args.damping,
            part_mass=args.part_mass,
            follow=not args.no_follow,
            local=local_model(local, packages) if local else None,
            packages=packages,
        ),
        fatal=(SetupError,),
    )
    _stop_on_signal(node.stop)
    recorder = None
    if args.record:
        from ..sim import FrameRecorder

        recorder = FrameRecorder(node.sim, args.record, interval=args.record_interval)
    told = 0

    def on_tick(node: Any) -> None:
        nonlocal told
        for event in node.rebuilds[told:]:
            what = ", ".join(f"{k} {' '.join(v)}" for k, v in event.items() if k in
                             ("added", "removed", "added_dofs", "removed_dofs") and v)  # fmt: skip
            print(f"kineverse: t = {event['stamp']:.2f} s, model version {event['version']}: "
                  f"scene rebuilt ({what or 'changed'})", file=sys.stderr, flush=True)  # fmt: skip
        told = len(node.rebuilds)
        if recorder is not None:
            recorder(node)

    passive = ", ".join(map(str, node.passive)) or "no objects"
    print(
        f"kineverse: simulating {args.robot} with {passive} "
        f"(camera {node.camera}, α = {args.noise:g}); commands on "
        f"{node.keys.commands(str(node.robot))}, observations on {node.keys.observations}",
        file=sys.stderr,
        flush=True,
    )
    for o in node.openings:
        print(f"kineverse: will open {o.part} to {o.q:g} at t = {o.t:g} s", file=sys.stderr)
    try:
        summary = node.run(args.duration, on_tick=on_tick)
    finally:
        if recorder is not None:
            summary_frames = recorder.close()
        node.close()
        session.close()
    if recorder is not None:
        summary["frames"] = summary_frames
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
        "--max-lag",
        type=float,
        default=0.1,
        metavar="S",
        help="a stall longer than S wall seconds slips the sim clock (counted in sim/status "
        "as clock_slip_s, slips) instead of being caught up in a burst of states; "
        "-1: never slip (default: %(default)s)",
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
    p.add_argument("--local-object", action="append", default=None,
                   metavar="FILE[=PREFIX][@X,Y,YAW]",
                   help="simulate (and observe) a URDF object the server does not know, its "
                   "root fixed at X, Y [m], YAW [rad] (default 0,0,0; PREFIX: the file's "
                   "stem); repeatable")  # fmt: skip
    p.add_argument("--no-follow", action="store_true",
                   help="keep the scene built at the start (default: objects uploaded, changed "
                   "or removed on the server are rebuilt into the running scene)")  # fmt: skip
    p.add_argument("--package", action="append", default=[], metavar="NAME=DIR",
                   help="where package://NAME/ points on this machine (repeatable): the "
                   "received models' meshes are resolved only there, in ROS_PACKAGE_PATH "
                   "and in the packages shipped with Kineverse")  # fmt: skip
    p.add_argument("--record", default=None, metavar="DIR", help="render PNG frames into DIR")
    p.add_argument(
        "--record-interval",
        type=float,
        default=0.5,
        help="sim seconds between frames (default: %(default)s)",
    )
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


def _serve_until_stopped(node: Any, session: Any, what: str) -> int:
    import gc

    # the models and compiled controllers are built: keep them out of the collector's
    # full passes, which otherwise stall a control cycle for tens of milliseconds
    gc.collect()
    gc.freeze()
    stop = threading.Event()
    _stop_on_signal(stop.set)
    print(f"kineverse: {what}", file=sys.stderr, flush=True)
    try:
        while not stop.wait(0.2):
            pass
    finally:
        node.close()
        session.close()
    return 0


def run_track(args: argparse.Namespace) -> int:
    from ..apps import TrackerNode

    session, node = _node(
        args,
        lambda session: TrackerNode(
            session,
            args.world,
            object=args.object,
            frames=args.frames,
            iterations=args.iterations,
            method=args.method,
            rate=args.rate,
            timeout=args.timeout,
        ),
    )
    what = (
        f"tracking {len(node.names)} DoF of {args.object} from {len(node.tracker.frames)} "
        f"frames ({args.method}, {args.iterations} iterations per update); estimates on "
        f"{node.keys.joint_states}"
    )
    return _serve_until_stopped(node, session, what)


def run_tidy(args: argparse.Namespace) -> int:
    from ..apps import TidyBehaviour, robot_setup

    setup = robot_setup(args.robot)

    def build(session: Any) -> Any:
        monitor = {"open_above": args.open_above, "closed_below": args.closed_below,
                   "confidence": args.confidence, "hold": args.hold}  # fmt: skip
        return TidyBehaviour(session, args.world, setup, object=args.object, monitor=monitor,
                             push_timeout=args.push_timeout, push_past=args.push_past,
                             timeout=args.timeout,
                             prepare=args.prepare, watch=args.watch_object or ())  # fmt: skip

    session, node = _node(args, build)
    what = (
        f"keeping {args.object} tidy with {setup.prefix} (open: q − {args.confidence:g}σ > "
        f"{args.open_above:g} for {args.hold:g} s; closed: q < {args.closed_below:g}); "
        f"commands on {node.keys.commands(setup.prefix)}"
    )
    return _serve_until_stopped(node, session, what)


def _add_track(commands: Any) -> None:
    p = commands.add_parser(
        "track",
        help="track an object's configuration from pose observations",
        description="Mirror the object's model, take pose observations from "
        "kineverse/<world>/observations, estimate the configuration with the "
        "configuration tracker and publish it as joint states (with per-DoF σ) for the "
        "frame publisher, the viewer and the tidy-up behaviour. Stops on Ctrl-C or SIGTERM.",
    )
    p.add_argument("--object", default="iai_kitchen", help="object path (default: %(default)s)")
    p.add_argument("--frames", nargs="+", default=None, metavar="LINK",
                   help="links to track (default: every link that moves)")  # fmt: skip
    p.add_argument("--iterations", type=int, default=3, help="per update (default: 3)")
    p.add_argument("--rate", type=float, default=30.0, help="max updates/s (default: 30)")
    p.add_argument("--method", choices=("default", "thesis"), default="default",
                   help="tracker method (default: %(default)s)")  # fmt: skip
    _connection(p)
    p.set_defaults(run=run_track, timeout=10.0)


def _add_tidy(commands: Any) -> None:
    p = commands.add_parser(
        "tidy",
        help="the tidy-up behaviour: push open parts of an object closed",
        description="The thesis' two-state behaviour: monitor the tracked configuration; "
        "when a DoF is open (beyond the threshold by the tracker's uncertainty, for a hold "
        "time), push it closed with the pushing controller, driven by the robot's measured "
        "state; otherwise tuck, return to the waiting pose and sweep the gaze along the "
        "kitchen. One command per robot joint state. Stops on Ctrl-C or SIGTERM.",
    )
    p.add_argument("--robot", choices=ROBOTS, required=True, help="robot (its model path: "
                   "pr2 or fetch)")  # fmt: skip
    p.add_argument("--object", default="iai_kitchen", help="object path (default: %(default)s)")
    p.add_argument("--open-above", type=float, default=0.05, help="m or rad (default: 0.05)")
    p.add_argument("--closed-below", type=float, default=0.01, help="m or rad (default: 0.01)")
    p.add_argument("--confidence", type=float, default=2.0, help="z of q − zσ (default: 2)")
    p.add_argument("--hold", type=float, default=0.3, help="s a decision must hold (default: 0.3)")
    p.add_argument("--push-timeout", type=float, default=60.0, help="s per push (default: 60)")
    p.add_argument("--push-past", type=float, default=0.05,
                   help="push this far past the closed limit (default: 0.05)")  # fmt: skip
    p.add_argument("--prepare", action="store_true",
                   help="build every DoF's pushing controller before starting (default: at "
                   "a DoF's first trigger)")  # fmt: skip
    p.add_argument("--watch-object", action="append", default=None, metavar="NAME",
                   help="an object that may appear on the server later (e.g. one "
                   "`kineverse learn` uploads): keep its parts closed too once it does "
                   "(repeatable)")  # fmt: skip
    _connection(p)
    p.set_defaults(run=run_tidy, timeout=10.0)


def add_commands(commands: Any, demos: Any) -> None:
    """Register ``sim``, ``track``, ``tidy`` and ``demo kitchen``."""
    _add_sim(commands)
    _add_track(commands)
    _add_tidy(commands)
    add_demo(demos)
