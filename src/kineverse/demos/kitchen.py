"""The full kitchen system (thesis §4.2.4): a model server, the MuJoCo simulator, the
tracker node and the tidy-up behaviour as separate processes; scripted openings; a report
with plots and rendered frames. ``kineverse demo kitchen --help``."""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path as FilePath
from typing import Any

from ..apps import KITCHEN, robot_setup, upload_changes
from ..errors import KineverseError
from ..network import free_endpoint
from ..sim import Opening
from ._kitchen_report import animate, metrics, plot, save_series
from ._kitchen_run import Fault, Processes, Recording
from ._kitchen_unknown import UnknownObject, plot_unknown

__all__ = ["DEFAULT_OPENINGS", "main", "run"]

#: a drawer within the robot's first look (used when no opening is given)
DEFAULT_OPENINGS = (Opening(f"{KITCHEN}/joints/sink_area_left_upper_drawer_main_joint", 0.3, 3.0),)


def _wait_for_line(file: FilePath, text: str, proc: Any, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if file.exists() and text in file.read_text(errors="replace"):
            return
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    log = file.read_text(errors="replace")[-2000:] if file.exists() else ""
    raise KineverseError(f"{file.stem} did not start ({text!r} not in its log):\n{log}")


def run(
    robot: str = "pr2",
    *,
    noise: float = 0.01,
    openings: Sequence[Opening] = DEFAULT_OPENINGS,
    duration: float = 30.0,
    out: str | FilePath = "kitchen",
    realtime_factor: float = 1.0,
    seed: int = 0,
    faults: Sequence[Fault] = (),
    record_interval: float | None = 0.5,
    progress: bool = True,
    startup_timeout: float = 600.0,
    track_options: Sequence[str] = (),
    tidy_options: Sequence[str] = (),
    unknown: UnknownObject | None = None,
) -> dict[str, Any]:
    """Run the scenario; returns the report (also written to ``out/report.json``).
    ``track_options`` / ``tidy_options`` are extra command-line options of the tracker and
    the behaviour (e.g. ``("--method", "thesis")``). ``unknown``: an object only the
    simulator knows (:func:`~kineverse.demos._kitchen_unknown.unknown_object`), learned
    by ``kineverse learn`` while the scenario runs; the report's ``unknown_object`` says
    when its model appeared and when its part was closed."""
    if unknown is not None:
        openings = [*openings, unknown.opening]
        tidy_options = [*tidy_options, "--watch-object", unknown.prefix]
    setup = robot_setup(robot)
    out = FilePath(out)
    out.mkdir(parents=True, exist_ok=True)
    for old in (*out.glob("*.log"), *out.glob("frames/*.png")):
        old.unlink()
    endpoint, world = free_endpoint(), "kitchen"
    procs = Processes(out, endpoint, world)
    recording = Recording()
    session = None
    previous = _exit_on_sigterm()
    try:
        journal = out / "journal.jsonl"
        journal.unlink(missing_ok=True)
        procs.start("server", "serve", "--journal", str(journal), connect=False)
        from ..network import OperationsClient, open_session

        session = open_session(connect=[endpoint])
        writer = OperationsClient(session, world, timeout=30.0)
        writer.submit(upload_changes(robot))
        writer.close()
        recording.listen(session, world, setup.prefix, KITCHEN)
        started = [("tracker", "kineverse: tracking"), ("tidy", "kineverse: keeping")]
        if unknown is not None:
            unknown.listen(session, world)
            started += unknown.start(procs)
        procs.start("tracker", "track", "--object", KITCHEN, "--timeout", "60", *track_options)
        procs.start(
            "tidy", "tidy", "--robot", robot, "--object", KITCHEN, "--timeout", "60", *tidy_options
        )
        for name, line in started:
            _wait_for_line(out / f"{name}.log", line, procs.running[name], startup_timeout)
        sim_args = ["sim", "--robot", setup.prefix, "--noise", str(noise), "--seed",
                    str(seed), "--duration", str(duration), "--realtime-factor",
                    str(realtime_factor)]  # fmt: skip
        for o in openings:
            sim_args += ["--open", f"{o.part}={o.q}@{o.t}"]
        for name, q in setup.rest.items():
            sim_args += ["--start", f"{setup.prefix}/joints/{name}={q}"]
        if unknown is not None:
            sim_args += unknown.sim_args()
        if record_interval:
            sim_args += ["--record", str(out / "frames"), "--record-interval", str(record_interval)]
        sim = procs.start("sim", *sim_args, "--timeout", "60")
        _supervise(procs, recording, sim, duration, list(faults), progress)
    finally:
        codes = procs.stop()
        recording.close()
        if unknown is not None:
            unknown.close()
        if session is not None:
            session.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    report = metrics(recording, openings)
    if unknown is not None:
        report["unknown_object"] = unknown.report(recording, report)
    summary = {k: v for k, v in report.items() if k != "error_series"}
    summary |= {"robot": robot, "alpha": noise, "duration_s": duration, "exit_codes": codes,
                "restarts": procs.restarts, "faults": [f.__dict__ for f in faults]}  # fmt: skip
    plot(recording, openings, report, out / "kitchen.png")
    save_series(recording, out / "series.npz")
    if unknown is not None:
        plot_unknown(unknown, recording, report["unknown_object"], out / "unknown.png")
    frames = sorted((out / "frames").glob("frame_*.png"))
    gif = animate(frames, out / "kitchen.gif")
    summary |= {"figure": str(out / "kitchen.png"), "frames": len(frames),
                "animation": str(gif) if gif else None}  # fmt: skip
    (out / "report.json").write_text(json.dumps(summary, indent=1))
    return summary


def _exit_on_sigterm() -> Any:
    """SIGTERM ends the run through its ``finally`` (every process stopped); returns the
    previous handler (None off the main thread, where signals cannot be set)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))


def _supervise(
    procs: Processes, rec: Recording, sim: Any, duration: float, faults: list[Fault], bar: bool
) -> None:
    """Wait for the simulator to finish (bounded), injecting the faults on the way."""
    from tqdm import tqdm

    pending = sorted(faults, key=lambda f: f.t)
    down: list[tuple[float, Fault]] = []
    deadline = time.monotonic() + 120.0 + 20.0 * duration  # the sim may run slower than 1×
    with tqdm(total=round(duration), unit="sim s", disable=not bar, leave=False) as progress:
        while sim.poll() is None and time.monotonic() < deadline:
            t = rec.sim_time
            progress.update(max(0, int(t) - progress.n))
            while pending and pending[0].t <= t:
                fault = pending.pop(0)
                procs.kill(fault.process)
                down.append((time.monotonic() + fault.downtime, fault))
            for item in [d for d in down if d[0] <= time.monotonic()]:
                down.remove(item)
                procs.restart(item[1].process)
            time.sleep(0.1)
    if sim.poll() is None:
        raise KineverseError(f"the simulator did not finish {duration} s in time")


def main(**kwargs: Any) -> dict[str, Any]:
    """``kineverse demo kitchen``: run and return the report."""
    return run(**kwargs)
