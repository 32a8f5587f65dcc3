"""``kineverse demo kitchen --unknown-object FILE``: a cabinet the robot has no model of,
loaded into the simulator only; the learner estimates its articulation from the pose
observations and uploads it, a tracker follows it and the tidy-up behaviour closes it."""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..sim import LocalObject, Opening
from ._kitchen_report import CLOSED

__all__ = ["DEFAULT_POSE", "UnknownObject", "unknown_object"]

#: beside the oven, front towards the robot, in the camera's view at the start of the
#: idle gaze sweep
DEFAULT_POSE = (1.65, 2.95, 3.14159265)


@dataclass
class UnknownObject:
    """The object only the simulator knows, the opening that shows it moving, and what
    the learner and the object's tracker published (:meth:`listen`)."""

    local: LocalObject
    opening: Opening
    learned_dof: str = ""  # the learner's name of the opened part's joint (its child link)
    events: list[dict[str, Any]] = field(default_factory=list)
    estimates: list[tuple[float, dict[str, float]]] = field(default_factory=list)

    def listen(self, session: Any, world: str) -> None:
        from ..sim import SimKeys, read_state

        keys = SimKeys(world)

        def on_learn(sample: Any) -> None:
            self.events.append(json.loads(sample.payload.to_bytes()))

        def on_state(sample: Any) -> None:
            values, doc = read_state(sample.payload.to_bytes())
            if "sigma" in doc and any(n.startswith(f"{self.prefix}/") for n in values):
                self.estimates.append((float(doc.get("stamp", 0.0)), values))

        self._subscribers = [
            session.declare_subscriber(f"{keys.root}/learn/status", on_learn),
            session.declare_subscriber(keys.joint_states, on_state),
        ]

    def close(self) -> None:
        for s in getattr(self, "_subscribers", ()):
            s.undeclare()
        self._subscribers = []

    @property
    def prefix(self) -> str:
        return self.local.prefix

    def sim_args(self) -> list[str]:
        o = self.local
        return ["--local-object", f"{o.file}={o.prefix}@{o.x},{o.y},{o.yaw}"]

    def start(self, procs: Any) -> list[tuple[str, str]]:
        """Start the learner and a tracker waiting for the learned model; returns the
        (process, log line) pairs that say they are up."""
        procs.start("learn", "learn", "--object", self.prefix, "--shapes", self.local.file,
                    "--timeout", "60")  # fmt: skip
        procs.start("track_unknown", "track", "--object", self.prefix, "--timeout", "3600")
        return [("learn", "kineverse: learning")]

    def report(self, rec: Any, report: dict[str, Any]) -> dict[str, Any]:
        """When the model appeared (sim time of the learner's upload), when the part was
        closed (the simulator's ground truth), the learned joints, and the learned
        model's tracking error. Triggers on the learned DoF (whose names the learner
        chose) are judged against the true part: ``report``'s false triggers are
        corrected in place."""
        stamps = np.array([t for t, _ in rec.truth])
        true_q = np.array([row.get(self.opening.part, np.nan) for _, row in rec.truth])

        def truth_at(t: float) -> float:
            i = max(0, int(np.searchsorted(stamps, t, side="right")) - 1)
            return float(true_q[i]) if len(true_q) else np.nan

        mine = [e for e in report["false_trigger_events"]
                if str(e.get("dof", "")).startswith(f"{self.prefix}/")]  # fmt: skip
        really = [e for e in mine if not truth_at(float(e["stamp"])) >= CLOSED]
        report["false_trigger_events"] = [
            e for e in report["false_trigger_events"] if e not in mine or e in really
        ]
        report["false_triggers"] = len(report["false_trigger_events"])
        learned = [e for e in self.events if e.get("event") == "learned"]
        part: dict[str, Any] = next(
            (p for p in report["parts"] if p["part"] == self.opening.part), {}
        )
        closed_at = None
        if part.get("closed"):
            closed_at = round(self.opening.t + float(part["time_to_close_s"]), 3)
        errors = [abs(v[self.learned_dof] - truth_at(t)) for t, v in self.estimates
                  if self.learned_dof in v]  # fmt: skip
        return {
            "object": self.prefix, "file": self.local.file, "part": self.opening.part,
            "opened_at_s": self.opening.t,
            "model_appeared_s": round(float(learned[0]["stamp"]), 3) if learned else None,
            "closed": bool(part.get("closed")), "closed_at_s": closed_at,
            "learned": learned[0]["edges"] if learned else None,
            "rejected": [e["reason"] for e in self.events if e.get("event") == "rejected"],
            "tracking_error": {
                "mean": round(float(np.nanmean(errors)), 4) if errors else None,
                "max": round(float(np.nanmax(errors)), 4) if errors else None,
            },
        }  # fmt: skip


def plot_unknown(unknown: UnknownObject, rec: Any, found: dict[str, Any], file: Any) -> None:
    """The unknown part's true q, its tracked q under the learned model, when the model
    appeared and the behaviour's events on it, in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 3.6))
    t = [s for s, _ in rec.truth]
    ax.plot(t, [row.get(unknown.opening.part, np.nan) for _, row in rec.truth],
            label=f"{unknown.opening.part} (truth)")  # fmt: skip
    est = [(s, v[unknown.learned_dof]) for s, v in unknown.estimates if unknown.learned_dof in v]
    if est:
        ax.plot(
            *zip(*est, strict=True), "--", lw=0.9, label=f"{unknown.learned_dof} (learned, tracked)"
        )
    if found["model_appeared_s"] is not None:
        ax.axvline(found["model_appeared_s"], color="C2", lw=1, label="model uploaded")
    for e in rec.events:
        if str(e.get("dof", "")).startswith(f"{unknown.prefix}/") and "q" in e:
            marker = {"trigger": "^", "closed": "o"}.get(e["event"], "x")
            ax.plot(e["stamp"], e["q"], marker, color="k", ms=6)
    ax.axhline(CLOSED, color="grey", lw=0.5)
    ax.set_xlabel("sim time [s]")
    ax.set_ylabel("q [m or rad]")
    closed = found["closed_at_s"]
    ax.set_title(f"unknown {unknown.prefix}: model at {found['model_appeared_s']} s, "
                 f"closed at {closed} s (▲ trigger, ● closed)", fontsize=10)  # fmt: skip
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(file, dpi=110)
    plt.close(fig)


def unknown_object(
    file: str,
    *,
    pose: tuple[float, float, float] = DEFAULT_POSE,
    opening: Opening | None = None,
    at: float = 1.0,
) -> UnknownObject:
    """The object of URDF ``file`` at ``pose`` (x, y, yaw), with ``opening`` (default:
    its first prismatic joint, else its first limited one, to 70 % of its range at sim
    time ``at``)."""
    from ..errors import KineverseError
    from ..kinematics import ArticulatedObject, PrismaticJoint, RevoluteJoint
    from ..model import Path
    from ..sim import local_model

    local = LocalObject(file, _stem(file), *pose)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        obj = local_model([local]).get(local.prefix)
    assert isinstance(obj, ArticulatedObject)
    joints = {j.name: j for j in obj.joints.values()}
    if opening is None:
        movable = [
            j
            for j in joints.values()
            if isinstance(j, (PrismaticJoint, RevoluteJoint))
            and j.limits.lower is not None
            and j.limits.upper is not None
        ]
        if not movable:
            raise KineverseError(f"{file} has no limited prismatic or revolute joint to open")
        j = next((j for j in movable if isinstance(j, PrismaticJoint)), movable[0])
        lo, hi = float(j.limits.lower), float(j.limits.upper)  # type: ignore[arg-type]
        opening = Opening(j.name, lo + 0.7 * (hi - lo), at)
    if opening.part not in joints:
        raise KineverseError(f"{file} has no joint {opening.part} (has {', '.join(joints)})")
    child = Path(joints[opening.part].child)[-1]
    return UnknownObject(local, opening, learned_dof=f"{local.prefix}/joints/{child}")


def _stem(file: str) -> str:
    from pathlib import Path

    return Path(file).stem
