"""``kineverse view``: the web viewer of a file, a live world or a recording; and
``kineverse record``: an MCAP recording of a live world."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import warnings
from pathlib import Path as FilePath
from typing import Any

from ..errors import KineverseError
from ._network import DEFAULT_ENDPOINT, _session, _wait_for_stop
from ._urdf import _packages, add_xacro_option, cli_message, load_urdf_file, xacro_args


def _needs(*modules: str, extra: str) -> None:
    from .._extras import require

    require("this command", extra, *modules)  # names the distribution, kineverse-framework


def load_model_file(
    file: str,
    *,
    prefix: str | None = None,
    packages: tuple[str, ...] | list[str] = (),
    xacro: tuple[str, ...] | list[str] = (),
) -> Any:
    """A model from a URDF or xacro file (``xacro``: NAME:=VALUE arguments), or from a
    saved model (JSON)."""
    from ..model import Model

    path = FilePath(file)
    if not path.is_file():
        raise KineverseError(f"no such file: {file}")
    if path.suffix == ".json":
        try:
            return Model.load(json.loads(path.read_text()))
        except ValueError as exc:
            raise KineverseError(f"{file} is not a saved model (JSON): {exc}") from None
    model = Model()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_urdf_file(
            model,
            file,
            prefix=prefix,
            packages=_packages(list(packages)),
            xacro_args=xacro_args(list(xacro)),
        )
    for w in caught:
        print(f"kineverse: warning: {cli_message(str(w.message))}", file=sys.stderr)
    return model


def _looks(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "shadows": args.shadows,
        "environment": args.environment,
        "full_meshes": args.full_meshes,
    }


def _announce(url: str) -> None:
    print(f"kineverse: viewer on {url} (Ctrl-C stops)", flush=True)


def run_view(args: argparse.Namespace) -> int:
    given = [x for x in (args.file, args.world, args.replay) if x is not None]
    if len(given) != 1:
        raise KineverseError("view needs exactly one of FILE, --world W or --replay FILE")
    _needs("viser", extra="viewer")
    session = None
    viewer: Any
    if args.replay is not None:
        _needs("mcap", "rosbags", extra="viewer,record")
        from ..viewer import ReplayViewer

        viewer = ReplayViewer(
            args.replay, host=args.host, port=args.port, on_serving=_announce, **_looks(args)
        )
    elif args.world is not None:
        from ..viewer import LiveViewer

        packages = _packages(args.package)  # the mirror's meshes resolve only inside these
        session = _session(args)
        try:
            viewer = LiveViewer(
                session,
                args.world,
                root=args.root,
                host=args.host,
                port=args.port,
                timeout=args.timeout,
                packages=packages,
                on_serving=_announce,
                **_looks(args),
            )
        except BaseException:
            session.close()
            raise
    else:
        from ..model import Model
        from ..viewer import Viewer

        if not FilePath(args.file).is_file():
            raise KineverseError(f"no such file: {args.file}")
        title = FilePath(args.file).name
        viewer = Viewer(
            Model(), root=args.root, host=args.host, port=args.port, title=title, **_looks(args)
        )
        _announce(viewer.url)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())  # also while the file is read
    try:
        if args.file is not None:  # served already: the browser loads its page meanwhile
            viewer.set_model(
                load_model_file(
                    args.file, prefix=args.prefix, packages=args.package, xacro=args.xacro_arg
                )
            )
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
        if session is not None:
            session.close()
    return 0


def run_record(args: argparse.Namespace) -> int:
    _needs("mcap", "rosbags", "zenoh", extra="record,network")

    from ..interop.mcap import WorldRecorder

    session = _session(args)
    try:
        recorder = WorldRecorder(
            session, args.world, args.out, root=args.root, rate=args.rate, timeout=args.timeout
        )
        until = f"for {args.duration:g} s" if args.duration else "Ctrl-C stops"
        print(
            f"kineverse: recording world {args.world!r} to {args.out} at {args.rate} Hz ({until})",
            flush=True,
        )
        try:
            if args.duration:
                threading.Event().wait(args.duration)
            else:
                _wait_for_stop()
        except KeyboardInterrupt:
            pass
        finally:
            recorder.close()
    finally:
        session.close()
    print(json.dumps({"out": str(args.out), "samples": recorder.samples}), flush=True)
    return 0


def _viewer_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default: %(default)s)")
    p.add_argument("--port", type=int, default=8080, help="port (default: %(default)s; 0: any)")
    p.add_argument("--shadows", action="store_true", help="cast shadows (slow without a GPU)")
    p.add_argument(
        "--full-meshes",
        action="store_true",
        help="draw every triangle (default: a mesh file of more than 20,000 triangles is "
        "drawn simplified to about that many)",
    )
    p.add_argument(
        "--environment",
        action="store_true",
        help="image-based lighting from an environment map (the browser needs 8-20 s to "
        "prepare it without a GPU before it shows the scene)",
    )


def _world_arguments(p: argparse.ArgumentParser, *, required: bool) -> None:
    p.add_argument(
        "--world",
        default=None,
        required=required,
        metavar="W",
        help="a model server's world (live)",
    )
    p.add_argument(
        "--connect",
        default=DEFAULT_ENDPOINT,
        metavar="ENDPOINT",
        help="the server's Zenoh endpoint (default: %(default)s)",
    )
    p.add_argument("--config", default=None, metavar="ZENOH.json5", help="a Zenoh configuration")
    p.add_argument(
        "--timeout",
        type=float,
        default=5.0,
        help="seconds to wait for the server (default: %(default)s)",
    )


def add_commands(commands: Any) -> None:
    view = commands.add_parser(
        "view",
        help="web viewer (viser) of a URDF, a saved model, a live world or a recording",
        description="Serve a browser view of a model: visual meshes (collision shapes and "
        "frames as toggles), a slider per free DoF within its limits and the model's paths. "
        "With --world it mirrors a model server live (changes appear as they happen; the "
        "sliders publish on, and follow, the world's joint-state stream); with --replay it "
        "plays an MCAP recording back with a time slider. Prints the URL; Ctrl-C stops.",
        epilog="examples:\n  kineverse view robot.urdf --port 8080\n"
        "  kineverse view --world default\n  kineverse view --replay run.mcap",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    view.add_argument("file", nargs="?", default=None, help="URDF, xacro or saved model (.json)")
    view.add_argument("--replay", default=None, metavar="FILE", help="an MCAP recording")
    view.add_argument("--prefix", default=None, help="model path of a URDF (default: its name)")
    view.add_argument("--root", default="", help="only frames below this model path")
    view.add_argument(
        "--package",
        action="append",
        default=[],
        metavar="NAME=DIR",
        help="where package://NAME/ points (repeatable); with --world, the only places "
        "besides ROS_PACKAGE_PATH and the installed packages where the mirror's meshes may be",
    )
    add_xacro_option(view)
    _viewer_arguments(view)
    _world_arguments(view, required=False)
    view.set_defaults(run=run_view)

    record = commands.add_parser(
        "record",
        help="record a live world to an MCAP file (ROS 2 encoding)",
        description="Mirror a model server's world and write /robot_description (URDF), "
        "/tf_static, /tf and /joint_states (from the world's joint-state stream) to an MCAP "
        "file that Foxglove opens, 'ros2 bag play' replays and 'kineverse view --replay' shows.",
        epilog="example:\n  kineverse record --world default --out run.mcap --duration 10",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    record.add_argument("--out", required=True, metavar="FILE", help="the .mcap file to write")
    record.add_argument("--rate", type=float, default=30.0, help="samples/s (default: %(default)s)")
    record.add_argument(
        "--duration", type=float, default=None, help="seconds to record (default: until Ctrl-C)"
    )
    record.add_argument("--root", default="", help="only frames below this model path")
    _world_arguments(record, required=True)
    record.set_defaults(run=run_record)
