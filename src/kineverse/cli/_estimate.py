"""``kineverse estimate``: learn an articulation model from observed poses of parts."""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ..errors import EstimationError, KineverseError
from ._estimate_input import observations as _observations
from ._network import _connection, _session


def _say(message: str) -> None:
    print(f"kineverse: {message}", file=sys.stderr, flush=True)


def _noise(args: argparse.Namespace, obs: Any) -> Any:
    from ..estimation import Noise

    base = obs.noise or Noise()
    position = base.position if args.sigma_position is None else args.sigma_position
    rotation = base.rotation if args.sigma_deg is None else np.radians(args.sigma_deg)
    if not (position > 0 and rotation > 0):
        raise EstimationError("--sigma-position and --sigma-deg must be positive")
    return Noise(position=float(position), rotation=float(rotation))


def _prefix(args: argparse.Namespace) -> str:
    if args.prefix:
        return str(args.prefix)
    stem = re.sub(r"[^A-Za-z0-9_]", "_", FilePath(args.file).stem) or "estimated"
    return stem if stem[0].isalpha() else f"estimated_{stem}"


def _edge(edge: Any) -> dict[str, Any]:
    def vec(v: Any) -> Any:
        return None if v is None else [round(float(x), 6) for x in v]

    row: dict[str, Any] = {
        "parent": edge.parent,
        "child": edge.child,
        "family": edge.family,
        "identifiable": edge.identifiable,
    }
    if edge.reason:
        row["reason"] = edge.reason
    fit = edge.fit
    if fit is None:
        return row
    q = fit.values[fit.inliers]
    res = fit.residuals[fit.inliers]
    row.update(
        axis=vec(fit.axis),
        origin=vec(fit.origin),
        pitch=round(fit.pitch, 6) if fit.family == "screw" else None,
        offset=[vec(r) for r in fit.offset[:3]],
        std={k: round(float(v), 6) for k, v in fit.std.items()},
        range=[np.round(q.min(axis=0), 6).tolist(), np.round(q.max(axis=0), 6).tolist()]
        if len(q)
        else None,
        inliers=round(float(fit.inliers.mean()), 4),
        rms_position_m=round(float(np.sqrt(np.mean(res[:, 0] ** 2))), 6),
        rms_rotation_deg=round(float(np.degrees(np.sqrt(np.mean(res[:, 1] ** 2)))), 4),
        bic=round(fit.bic, 3),
        values=np.round(fit.values, 6).tolist(),
    )
    return row


def _print_table(result: Any) -> None:
    for e in result.edges:
        if e.fit is None:
            print(f"{e.parent} -> {e.child}: not identifiable ({e.reason})")
            continue
        fit = e.fit
        text = f"{e.parent} -> {e.child}: {fit.family}"
        if fit.axis is not None:
            text += f", axis {np.round(fit.axis, 3).tolist()}"
            if "axis_deg" in fit.std:
                text += f" (1σ {fit.std['axis_deg']:.2f}°)"
        if fit.origin is not None:
            where = "about" if fit.family == "spherical" else "through"
            text += f", {where} {np.round(fit.origin, 3).tolist()} m"
        if fit.family == "screw":
            text += f", pitch {fit.pitch:.4f} m/rad"
        q = fit.values[fit.inliers]
        if fit.family == "planar" and len(q):
            lo, hi = q.min(axis=0), q.max(axis=0)
            text += f", x [{lo[0]:.3f}, {hi[0]:.3f}] m, y [{lo[1]:.3f}, {hi[1]:.3f}] m"
            text += f", θ [{lo[2]:.3f}, {hi[2]:.3f}] rad"
        elif fit.family == "spherical" and len(q):
            text += f", turning up to {np.linalg.norm(q, axis=1).max():.3f} rad from the rest"
        elif fit.family != "fixed" and len(q):
            unit = {"prismatic": "m", "path": "(s along the path)"}.get(fit.family, "rad")
            text += f", range [{q.min():.3f}, {q.max():.3f}] {unit}"
        print(text + f", {fit.inliers.mean():.0%} inliers")


def _root_pose(poses: np.ndarray) -> np.ndarray:
    """The mean of a part's observed poses (chordal mean of the rotations)."""
    out = np.eye(4)
    u, _, vt = np.linalg.svd(poses[:, :3, :3].sum(axis=0))
    out[:3, :3] = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    out[:3, 3] = np.median(poses[:, :3, 3], axis=0)
    return out


def _identifiable(result: Any) -> Any:
    """The articulation without its non-identifiable edges and what hangs below them."""
    from ..estimation import Articulation

    reached, kept = {result.root}, []
    for e in result.edges:  # breadth-first: a parent comes before its children
        if e.identifiable and e.parent in reached:
            reached.add(e.child)
            kept.append(e)
    parts = tuple(p for p in result.parts if p in reached)
    return Articulation(result.root, parts, tuple(kept), result.pairs, result.noise)


def _model(args: argparse.Namespace, result: Any, obs: Any, base: Any = None) -> Any:
    """The learned object's operations in a model (after ``base``'s, if given); with
    ``--parent``, its root part fixed to that frame at its mean observed pose."""
    from ..estimation import add_articulation
    from ..kinematics import FixedJoint, Frame, insert_joint
    from ..model import Create, Model, Path

    model = base if base is not None else Model()
    prefix = Path(_prefix(args))
    if model.has(prefix):
        raise KineverseError(f"{prefix} exists already: choose another --prefix")
    if args.parent and not model.has(Path(args.parent)):
        model.append(f"create {args.parent}", Create(Path(args.parent), Frame()))
    add_articulation(model, _identifiable(result), prefix)
    if args.parent:
        root = prefix / "links" / result.root
        name = str(prefix / "joints" / f"{result.root}__base")
        joint = FixedJoint(name, Path(args.parent), root, origin=_root_pose(obs.poses[result.root]))
        insert_joint(model, name, joint, after=f"create {root}")
    return model


def _upload(args: argparse.Namespace, result: Any, obs: Any) -> int:
    from ..model import Append, Model
    from ..network import OperationsClient

    session = _session(args)
    try:
        paths = [_prefix(args), *([args.parent] if args.parent else [])]
        client = OperationsClient(session, args.world, paths=paths, timeout=args.timeout)
        try:
            model = Model.load(client.model.save())  # what the new operations build on
            known = len(model.operations)
            _model(args, result, obs, model)
            changes = [Append(t, op) for t, op in model.operations[known:]]
            version = client.submit(changes)
        finally:
            client.close()
    finally:
        session.close()
    _say(f"uploaded {len(changes)} operations under {_prefix(args)} (version {version})")
    return len(changes)


def run_estimate(args: argparse.Namespace) -> int:
    from ..estimation import FAMILIES, estimate_articulation

    obs = _observations(args)
    families = tuple(args.families.split(",")) if args.families else FAMILIES
    if obs.dropped:
        _say(f"{obs.dropped} time steps left out: not every part was observed then")
    result = estimate_articulation(
        obs.poses, families, root=args.root, noise=_noise(args, obs), timestamps=obs.times
    )
    summary: dict[str, Any] = {
        "root": result.root,
        "parts": list(result.parts),
        "observations": len(obs.times),
        "dropped": obs.dropped,
        "edges": [_edge(e) for e in result.edges],
    }
    if args.out:
        doc = _model(args, result, obs).save()
        try:
            FilePath(args.out).write_text(json.dumps(doc))
        except OSError as exc:
            raise KineverseError(f"cannot write {args.out}: {exc.strerror or exc}") from None
        _say(f"saved the learned model ({len(doc['operations'])} operations) to {args.out}")
        summary["model"] = str(args.out)
    if args.upload:
        summary["uploaded"] = _upload(args, result, obs)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_table(result)
    left = set(result.parts) - set(_identifiable(result).parts)
    if left and (args.out or args.upload):
        _say(f"not written (no identifiable joint to them): {', '.join(sorted(left))}")
    return 0


def add_commands(commands: Any) -> None:
    p = commands.add_parser(
        "estimate",
        help="learn an articulation model from observed poses (JSON lines or MCAP)",
        description="Fit every joint family (fixed, prismatic, revolute, screw, planar, "
        "spherical and a generic 1-DoF path) "
        "between every pair of "
        "observed parts (sample consensus, robust least squares, BIC), take the minimum "
        "spanning tree as the structure and print each edge; optionally save the learned "
        "model or upload it to a server. OBS_FILE is JSON lines, one observation per line: "
        '{"part": NAME, "t": SECONDS, "pose": 4x4 rows} or "xyz": [x, y, z] with "quat": '
        '[qx, qy, qz, qw], optionally "sigma": [POSITION_M, ROTATION_RAD]; or an MCAP '
        "recording (e.g. from 'kineverse record'), whose /tf frames are the parts.",
        epilog="examples:\n  kineverse estimate cabinet.jsonl --json\n"
        "  kineverse estimate run.mcap --frames room,door,drawer --out cabinet.json\n"
        "  kineverse estimate cabinet.jsonl --upload --parent world --prefix cabinet",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", metavar="OBS_FILE", help="observations: JSON lines or MCAP")
    p.add_argument("--out", default=None, metavar="MODEL.json", help="save the learned model")
    p.add_argument("--upload", action="store_true", help="send the learned model to a server")
    p.add_argument("--json", action="store_true", help="print the per-edge result as JSON")
    p.add_argument("--root", default=None, help="the root part (default: the first part)")
    p.add_argument(
        "--frames", action="append", default=None, metavar="A,B,...",
        help="the parts to use (default: all; for MCAP, the frames /tf moves)",
    )  # fmt: skip
    p.add_argument(
        "--families", default=None, metavar="F,G,...",
        help="candidate families (default: all, kineverse.estimation.FAMILIES)",
    )  # fmt: skip
    p.add_argument(
        "--sigma-position", type=float, default=None, metavar="M",
        help="observation noise, position [m] per axis (default: the file's sigma, else 0.005)",
    )  # fmt: skip
    p.add_argument(
        "--sigma-deg", type=float, default=None, metavar="DEG",
        help="observation noise, rotation [deg] per axis (default: the file's sigma, else 2)",
    )  # fmt: skip
    p.add_argument(
        "--prefix", default=None, help="model path of the learned object (default: file stem)"
    )
    p.add_argument(
        "--parent", default=None, metavar="FRAME",
        help="fix the root part to this frame at its mean observed pose (created if missing)",
    )  # fmt: skip
    _connection(p)
    p.set_defaults(run=run_estimate)
