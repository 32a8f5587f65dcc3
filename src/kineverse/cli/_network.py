"""Network commands: ``kineverse serve``, ``list`` and ``publish-frames`` here, and the
connection options and helpers that ``upload``, ``save``/``load``, ``show`` and the other
network commands (in their own modules) share."""

from __future__ import annotations

import argparse
import logging
import signal
import socket
import sys
import threading
import time
from typing import Any

from ..errors import KineverseError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
STARTUP_GRACE = 3.0  # [s] a server being started at the same time may take this long


def _session(args: argparse.Namespace, *, serve: bool = False) -> Any:
    from ..network import open_session

    if args.config:
        return open_session(config_file=args.config)
    if serve:
        try:
            return open_session(listen=[args.listen])
        except Exception as exc:  # zenoh.ZError: the endpoint is taken or invalid
            if "in use" not in str(exc).lower():
                text = str(exc)  # Zenoh's message, without its wrapper and source locations
                text = text.split('msg: "', 1)[-1] if 'msg: "' in text else text
                reason = text.split(" at /", 1)[0]
                raise KineverseError(
                    f"cannot listen on {args.listen} ({reason}); an endpoint looks like "
                    f"tcp/127.0.0.1:7447"
                ) from None
            raise KineverseError(
                f"{args.listen} is already in use (another 'kineverse serve'?): stop it, or "
                f"serve on another port with --listen tcp/127.0.0.1:<port> and pass the same "
                f"endpoint to the clients with --connect"
            ) from None
    _check_listening(args.connect, grace=min(args.timeout, STARTUP_GRACE))
    return open_session(connect=[args.connect])


def _check_listening(endpoint: str, grace: float) -> None:
    """Fail soon when nothing accepts TCP connections at a ``tcp/host:port`` endpoint
    (Zenoh would keep retrying until the command's timeout); a server still starting
    (``kineverse serve & kineverse upload ...``) gets ``grace`` seconds."""
    kind, _, address = endpoint.partition("/")
    host, _, port = address.rpartition(":")
    if kind != "tcp" or not port.isdigit():
        return  # other transports: let Zenoh decide
    deadline = time.monotonic() + grace
    while True:
        try:
            socket.create_connection((host.strip("[]"), int(port)), timeout=1.0).close()
            return
        except OSError as exc:
            if time.monotonic() >= deadline:
                raise KineverseError(
                    f"nothing listens at {endpoint} ({exc.strerror or exc}): start a server "
                    f"with 'kineverse serve' (or pass its endpoint with --connect)"
                ) from None
            time.sleep(0.1)


_said: set[str] = set()


def _say_once(message: str) -> None:
    if message not in _said:
        _said.add(message)
        print(message, file=sys.stderr, flush=True)


def _wait_for_stop() -> None:
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass


def run_serve(args: argparse.Namespace) -> int:
    from ..network import ModelServer

    session = _session(args, serve=True)
    logging.basicConfig(level=logging.WARNING, format="kineverse: %(message)s")
    try:
        server = ModelServer(session, args.world, journal=args.journal, recover=args.recover)
    except OSError as exc:  # the journal's directory is missing, not writable, ...
        session.close()
        raise KineverseError(
            f"cannot open the journal {args.journal}: {exc.strerror or exc}"
        ) from None
    except BaseException:
        session.close()  # else Zenoh's threads keep the process alive after the error
        raise
    where = f"config {args.config}" if args.config else args.listen
    print(
        f"kineverse: serving world {args.world!r} on {where} (model version "
        f"{server.model.version}, {len(server.model.tags)} operations)",
        flush=True,
    )
    _wait_for_stop()
    server.close()
    session.close()
    print("kineverse: server stopped", file=sys.stderr)
    return 0


def _worlds(session: Any) -> list[str]:
    """The worlds whose servers' liveliness tokens this session sees (for error hints)."""
    try:
        replies = session.liveliness().get("kineverse/*/server", timeout=1.0)
        keys = [str(r.ok.key_expr) for r in replies if r.ok is not None]
    except Exception:  # only a hint: never hide the error it belongs to
        return []
    return sorted({k.split("/")[1] for k in keys if k.count("/") == 2})


class _Client:
    """A model client for one command: opened, used, closed."""

    def __init__(self, args: argparse.Namespace) -> None:
        from ..network import ModelClient

        self.session = _session(args)
        try:
            self.client = ModelClient(
                self.session, args.world, root=getattr(args, "root", ""), timeout=args.timeout
            )
        except KineverseError as exc:
            worlds = _worlds(self.session) if "no server answered" in str(exc) else []
            self.session.close()
            if worlds and args.world not in worlds:
                raise KineverseError(
                    f"no server of world {args.world!r} answered; the servers reachable here "
                    f"serve {', '.join(map(repr, worlds))}: pass --world NAME"
                ) from None
            raise
        except BaseException:
            self.session.close()
            raise

    def __enter__(self) -> Any:
        return self.client

    def __exit__(self, *_: Any) -> None:
        self.client.close()
        self.session.close()


def run_list(args: argparse.Namespace) -> int:
    with _Client(args) as client:
        paths = client.paths(args.path, depth=args.depth)
        if args.path and not paths and not client.has(args.path):
            raise KineverseError(
                f"the server's model has nothing at {args.path!r}; 'kineverse list' shows "
                f"the top-level paths"
            )
    for p in paths:
        print(p)
    return 0


def run_publish_frames(args: argparse.Namespace) -> int:
    from ..network import FramePublisher

    while True:
        try:
            session = _session(args)
        except KineverseError as exc:
            if not args.wait:
                raise
            _say_once(f"kineverse: waiting for a server ({exc})")
            time.sleep(1.0)
            continue
        try:
            publisher = FramePublisher(
                session, args.world, root=args.root, rate=args.rate, timeout=args.timeout
            )
            break
        except BaseException as exc:
            session.close()  # else Zenoh's threads keep the process alive after the error
            if not (args.wait and isinstance(exc, KineverseError)):
                raise
            _say_once(f"kineverse: waiting for a server ({exc})")
    print(
        f"kineverse: publishing the frames of world {args.world!r} at {args.rate} Hz on "
        f"{publisher.keys.frames} (static: {publisher.keys.frames_static}); joint states "
        f"from {publisher.keys.joint_states}",
        flush=True,
    )
    _wait_for_stop()
    publisher.close()
    session.close()
    return 0


def _connection(p: argparse.ArgumentParser, *, serve: bool = False) -> None:
    p.add_argument("--world", default="default", help="world name (default: %(default)s)")
    if serve:
        p.add_argument(
            "--listen",
            default=DEFAULT_ENDPOINT,
            metavar="ENDPOINT",
            help="Zenoh endpoint to listen on (default: %(default)s)",
        )
    else:
        p.add_argument(
            "--connect",
            default=DEFAULT_ENDPOINT,
            metavar="ENDPOINT",
            help="the server's Zenoh endpoint (default: %(default)s)",
        )
        p.add_argument(
            "--timeout",
            type=float,
            default=5.0,
            help="seconds to wait for the server (default: %(default)s)",
        )
    p.add_argument(
        "--config",
        default=None,
        metavar="ZENOH.json5",
        help="a Zenoh configuration (router/client mode, TLS, access control)",
    )


def add_commands(commands: Any) -> None:
    serve = commands.add_parser(
        "serve",
        help="run a model server (Zenoh, peer on loopback by default)",
        description="Hold a model, apply change batches from clients atomically, journal "
        "them and publish the changes. Stops on Ctrl-C or SIGTERM.",
    )
    _connection(serve, serve=True)
    serve.add_argument(
        "--journal",
        default=None,
        metavar="FILE",
        help="append-only, checksummed journal; replayed on start",
    )
    serve.add_argument(
        "--recover",
        action="store_true",
        help="if the journal is corrupt, start from its last good line (logged; the rest "
        "is kept in FILE.corrupt-<time>) instead of refusing to start",
    )
    serve.set_defaults(run=run_serve)

    from ._upload import add_upload_command  # it builds on this module

    add_upload_command(commands)

    ls = commands.add_parser(
        "list", help="list the server's model paths", description="List model paths."
    )
    ls.add_argument("path", nargs="?", default="", help="root (default: the whole model)")
    ls.add_argument("--depth", type=int, default=1, help="levels below PATH (default: 1)")
    _connection(ls)
    ls.set_defaults(run=run_list)

    from ._saved import add_saved_commands  # they build on this module

    add_saved_commands(commands)

    from ._show import add_show_command  # it builds on this module

    add_show_command(commands)

    pf = commands.add_parser(
        "publish-frames",
        help="publish the poses of the model's frames (robot_state_publisher)",
        description="Mirror the served model, take joint states from "
        "kineverse/<world>/joint_states ({'v': 2, 'name': [...], 'position': [...]}) and "
        "publish T_world_frame of every frame at a fixed rate; static frames once (and to "
        "late joiners on query). Stops on Ctrl-C or SIGTERM.",
    )
    pf.add_argument("--root", default="", help="only frames below this path")
    pf.add_argument("--rate", type=float, default=30.0, help="Hz (default: %(default)s)")
    pf.add_argument(
        "--wait",
        action="store_true",
        help="wait for the server to come up (default: exit with an error if there is none)",
    )
    _connection(pf)
    pf.set_defaults(run=run_publish_frames)
