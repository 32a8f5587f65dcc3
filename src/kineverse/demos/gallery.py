"""The gallery of Table 4.1: one example per capability, each a model plus a picture.

``kineverse demo gallery`` writes a PNG per example (frames drawn as a stick figure,
matplotlib offscreen) and ``table_4_1.md``, the capability table, filled from the checks
each example runs. The platform and the faucet are reconstructions from the parameters the
issue quotes (thesis eq. 4.2–4.4 and 4.10–4.11), not transcriptions of the equations.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import assets
from .. import math as km
from .._extras import install_hint
from ..errors import KineverseError, MissingExtraError
from ..kinematics import (
    BallJoint,
    Connect,
    DiffDriveJoint,
    Frame,
    Mesh,
    RevoluteJoint,
    RigidBody,
    ScrewJoint,
    Shape,
    frames,
    insert_joint,
    load_urdf,
)
from ..model import Create, Model, Path, SetConstraint
from . import fourbar
from ._gallery_decor import DECORATIONS

DATA = assets.ROOT
MESHES = DATA / "kineverse_experiment_world" / "meshes"


def _looks(*files: str, T: Any = None) -> tuple[Shape, ...]:
    """Visual shapes from the thesis' mechanism meshes."""
    t = np.eye(4) if T is None else np.asarray(T, dtype=float)
    return tuple(Shape(Mesh(str(MESHES / f), uri=f), t) for f in files)


@dataclass(frozen=True)
class Example:
    """A gallery entry: the capability it shows, whether URDF / the thesis' system could
    express it, and a builder returning (model, state, check) — check() → bool."""

    name: str
    capability: str
    urdf: bool
    thesis: bool
    build: Callable[[], tuple[Model, dict, Callable[[], bool]]]


def _urdf(file: str, prefix: str) -> Model:
    m = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(m, DATA / file, prefix=prefix)
    return m


def _fk_close(m: Model, state: dict) -> bool:
    return all(np.all(np.isfinite(_numeric(f.pose, state))) for f in frames(m).values())


def fetch_chain() -> tuple[Model, dict, Callable[[], bool]]:
    m = _urdf("kineverse_experiment_world/urdf/fetch_arm_no_gripper.urdf", "arm")
    state = {s: 0.4 for f in frames(m).values() for s in _symbols(f.pose)}
    return m, state, lambda: _fk_close(m, state)


def fetch_tree() -> tuple[Model, dict, Callable[[], bool]]:
    m = _urdf("kineverse_experiment_world/urdf/fetch_arm_head_torso_no_gripper.urdf", "fetch")
    state = {s: 0.3 for f in frames(m).values() for s in _symbols(f.pose)}
    return m, state, lambda: _fk_close(m, state)


def gripper_mimic() -> tuple[Model, dict, Callable[[], bool]]:
    m = _urdf("kineverse_experiment_world/urdf/fetch_gripper.urdf", "gripper")
    obj = m.get("gripper")
    dofs = [s for j in obj.joints.values() for s in j.dofs()]
    state = {s: 0.03 for s in dofs}

    def check() -> bool:  # one DoF drives both fingers
        return (
            len(dofs) == 1 and len({s for f in frames(m).values() for s in _symbols(f.pose)}) == 1
        )

    return m, state, check


def fetch_diffdrive() -> tuple[Model, dict, Callable[[], bool]]:
    m = _urdf("fetch_description/robots/fetch.urdf", "fetch")
    m.insert_before("create fetch", "create world", Create("world", Frame()))
    base = DiffDriveJoint(
        "fetch/joints/base",
        Path("world"),
        Path("fetch/links/base_link"),
        wheel_radius=0.06,
        wheel_separation=0.3748,
    )
    insert_joint(m, "fetch/joints/base", base, after="create fetch/links/base_link")
    gripper = km.position_of(m.get("fetch/links/gripper_link/pose"))
    state = {s: 0.2 for s in _symbols(gripper)}

    def check() -> bool:  # eq. 4.9: wheels move the gripper in x and y, never in z
        wl, _ = base.wheels
        return wl in km.gradient(gripper[0]) and wl not in km.gradient(gripper[2])

    return m, state, check


def pr2() -> tuple[Model, dict, Callable[[], bool]]:
    import sysconfig

    root = FilePath(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data"
    if not root.is_dir():
        raise MissingExtraError(
            f"the gallery's PR2 needs example-robot-data, which is not installed: "
            f"{install_hint('robots')}",
            extra="robots",
            modules=("example_robot_data",),
        )
    m = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(m, root / "robots/pr2_description/urdf/pr2.urdf", prefix="pr2")
    state = {s: 0.1 for f in frames(m).values() for s in _symbols(f.pose)}
    return m, state, lambda: _fk_close(m, state)


#: crank radius r and connecting-rod length d of the crank-slider [m]
CRANK_R, ROD_D = 0.05, 0.15


def crank_slider() -> tuple[Model, dict, Callable[[], bool]]:
    theta = km.Position("piston/crank")
    pin = km.point3(CRANK_R * km.sin(theta), 0, CRANK_R * km.cos(theta))
    height = CRANK_R * km.cos(theta) + km.sqrt(ROD_D**2 - (CRANK_R * km.sin(theta)) ** 2)
    m = Model()
    m.append("create piston", Create("piston", {"links": {}}))
    m.append("crank", Create("piston/links/crank", RigidBody(pose=km.rotation_y(theta))))
    m.append(
        "pin",
        Create(
            "piston/links/pin",
            RigidBody(
                parent=Path("piston/links/crank"), pose=km.translation(pin[0], pin[1], pin[2])
            ),
        ),
    )
    m.append(
        "piston",
        Create(
            "piston/links/piston",
            RigidBody(
                parent=Path("piston/links/pin"),
                pose=km.translation(0, 0, height),
                visuals=_looks("piston.obj"),
            ),
        ),
    )
    tilt = km.atan2(-pin[0], height - pin[2])  # the rod points from the pin to the piston
    m.append(
        "rod",
        Create(
            "piston/links/rod",
            RigidBody(
                pose=km.translation(pin[0], pin[1], pin[2]) @ km.rotation_y(tilt),
                visuals=_looks("connecting_rod.obj"),
            ),
        ),
    )

    def check() -> bool:  # the rod keeps its length and the height has the closed form
        for t in np.linspace(0, 2 * np.pi, 25):
            s = {theta: t}
            p = _numeric(m.get("piston/links/pin/pose"), s)[:3, 3]
            h = _numeric(m.get("piston/links/piston/pose"), s)[:3, 3]
            closed = CRANK_R * np.cos(t) + np.sqrt(ROD_D**2 - CRANK_R**2 * np.sin(t) ** 2)
            if abs(np.linalg.norm(h - p) - ROD_D) > 1e-12 or abs(h[2] - closed) > 1e-12:
                return False
        return True

    return m, {theta: 0.6}, check


#: the compartment door: the handle unlocks the door beyond this angle [rad]
UNLOCK = 0.6


def locked_door() -> tuple[Model, dict, Callable[[], bool]]:
    door, handle = km.Position("compartment/door"), km.Position("compartment/handle")
    m = Model()
    m.append("create", Create("compartment", {"links": {}, "joints": {}, "limits": {}}))
    m.append("base", Create("compartment/links/body", RigidBody(visuals=_looks("compartment.obj"))))
    m.append(
        "create door",
        Create("compartment/links/door", RigidBody(visuals=_looks("compartment_door.obj"))),
    )
    m.append(
        "create handle",
        Create("compartment/links/handle", RigidBody(visuals=_looks("compartment_handle.obj"))),
    )
    m.append(
        "door joint",
        Create(
            "compartment/joints/door",
            RevoluteJoint(
                "compartment/door",
                Path("compartment/links/body"),
                Path("compartment/links/door"),
                km.translation(0.25, -0.2, 0),
                axis=(0, 0, 1),
            ),
        ),
    )
    m.append(
        "handle joint",
        Create(
            "compartment/joints/handle",
            RevoluteJoint(
                "compartment/handle",
                Path("compartment/links/door"),
                Path("compartment/links/handle"),
                km.translation(0.02, 0.35, 0.1),
                axis=(1, 0, 0),
            ),
        ),
    )
    m.append(
        "connect door",
        Connect("compartment/joints/door", "compartment/links/body", "compartment/links/door"),
    )
    m.append(
        "connect handle",
        Connect("compartment/joints/handle", "compartment/links/door", "compartment/links/handle"),
    )
    # eq. 4.5–4.7 in spirit: the door always closes, opens only while the handle is turned
    m.append(
        "door lock",
        SetConstraint(
            "compartment/limits/door_speed", -0.5, 0.5 * km.gt(handle, UNLOCK), door.derivative()
        ),
    )
    m.append("door range", SetConstraint("compartment/limits/door", 0.0, 1.6, door))
    m.append("handle range", SetConstraint("compartment/limits/handle", 0.0, 1.0, handle))

    def check() -> bool:
        from ..motion import ControlledValue, QPController, SoftConstraint, run

        cons = m.constraints_affecting([door, handle, door.derivative()])
        controlled = [ControlledValue(door.derivative(), weight=0.01)]
        goal = [SoftConstraint("open", 1.2, 1.2, door, 1.0)]
        ctrl = QPController(controlled, cons, goal, dt=0.1, backend="casadi")
        stuck = run(ctrl, {door: 0.0, handle: 0.0}, iterations=50)
        opened = run(ctrl, {door: 0.0, handle: 0.8}, iterations=50)
        close = QPController(
            controlled, cons, [SoftConstraint("close", 0, 0, door, 1.0)], dt=0.1, backend="casadi"
        )
        closed = run(close, {door: 1.2, handle: 0.0}, iterations=50)
        return (
            stuck.state[door] < 1e-6
            and abs(opened.state[door] - 1.2) < 1e-3
            and closed.state[door] < 1e-3
        )

    return m, {door: 0.7, handle: 0.8}, check


def screw_and_ball() -> tuple[Model, dict, Callable[[], bool]]:
    m = Model()
    m.append("create", Create("mech", {"links": {}, "joints": {}}))
    looks = {
        "base": _looks("screw_thread.obj")
        + _looks("ball_joint_socket.obj", T=km.translation(0.3, 0, -0.3)),
        "nut": _looks("regular_nut.obj"),
        "ball": _looks("ball_joint.obj"),
    }
    for name in ("base", "nut", "ball"):
        m.append(f"create {name}", Create(f"mech/links/{name}", RigidBody(visuals=looks[name])))
    screw = ScrewJoint(
        "mech/screw", Path("mech/links/base"), Path("mech/links/nut"), axis=(0, 0, 1), pitch=0.01
    )
    ball = BallJoint(
        "mech/ball",
        Path("mech/links/base"),
        Path("mech/links/ball"),
        km.translation(0.3, 0, 0),
        cone_limit=0.8,
    )
    for name, joint in (("screw", screw), ("ball", ball)):
        m.append(f"joint {name}", Create(f"mech/joints/{name}", joint))
        m.append(f"connect {name}", Connect(f"mech/joints/{name}", "mech/links/base", joint.child))
    q = screw.symbol()
    state = {q: 6.0, **{s: 0.2 for s in ball.dofs()}}

    def check() -> bool:  # the nut advances pitch per radian
        z = _numeric(m.get("mech/links/nut/pose"), {q: 2 * np.pi})[2, 3]
        return abs(z - 0.01 * 2 * np.pi) < 1e-12 and "cone" in ball.constraints

    return m, state, check


def four_bar() -> tuple[Model, dict, Callable[[], bool]]:
    theta, phi, psi = fourbar.symbols()
    m = Model()
    m.append("create", Create("fourbar", {"links": {}}))
    crank = km.rotation_z(theta) @ km.translation(fourbar.CRANK, 0, 0)
    coupler = crank @ km.rotation_z(phi) @ km.translation(fourbar.COUPLER, 0, 0)
    rocker = km.translation(fourbar.GROUND, 0, 0) @ km.rotation_z(psi)
    links = (
        ("ground", None, np.eye(4)),
        ("crank", "ground", crank),
        ("coupler", "crank", coupler),
        ("rocker_pivot", "ground", km.translation(fourbar.GROUND, 0, 0)),
        ("rocker", "rocker_pivot", rocker @ km.translation(fourbar.ROCKER, 0, 0)),
    )
    for name, parent, pose in links:
        m.append(
            f"link {name}",
            Create(
                f"fourbar/links/{name}",
                RigidBody(
                    parent=None if parent is None else Path(f"fourbar/links/{parent}"), pose=pose
                ),
            ),
        )
    rows = fourbar.sweep(72)
    state = {theta: rows[9, 0], phi: rows[9, 1], psi: rows[9, 2]}
    return m, state, lambda: float(np.max(rows[:, 3])) <= 1e-9


#: the pitch/roll platform: mount offset, bridge length [m], null angle [rad], actuator range
MOUNT, BRIDGE, NULL_ANGLE, ACTUATOR = 0.1, 0.14, np.pi / 5, (0.10, 0.15)


def platform() -> tuple[Model, dict, Callable[[], bool]]:
    """Two linear actuators tilt a platform about its anchor (pitch and roll).

    Each actuator (length l, between its base at the mount offset and the end of a
    bridge of fixed length pivoting at the anchor) sets its bridge angle by the law of
    cosines, α = acos((m² + b² − l²)/(2mb)); the tilt is α − α(l_min) + null angle
    offset. (A reconstruction from the parameters of thesis eq. 4.2–4.4.)
    """
    l1, l2 = km.Position("platform/actuator_1"), km.Position("platform/actuator_2")

    def alpha(length: Any) -> Any:
        return km.acos((MOUNT**2 + BRIDGE**2 - length * length) / (2 * MOUNT * BRIDGE))

    pitch = alpha(l1) - alpha(ACTUATOR[0]) - NULL_ANGLE / 4
    roll = alpha(l2) - alpha(ACTUATOR[0]) - NULL_ANGLE / 4
    m = Model()
    m.append("create", Create("platform", {"links": {}, "limits": {}}))
    m.append("anchor", Create("platform/links/anchor", RigidBody()))
    ends = {}
    for i, (length, angle_axis) in enumerate(((l1, 1), (l2, 0)), start=1):
        a = alpha(length)
        base = km.translation(MOUNT, 0, 0) if angle_axis == 1 else km.translation(0, MOUNT, 0)
        end = (
            km.translation(BRIDGE * km.cos(a), 0, BRIDGE * km.sin(a))
            if angle_axis == 1
            else km.translation(0, BRIDGE * km.cos(a), BRIDGE * km.sin(a))
        )
        m.append(
            f"base {i}",
            Create(
                f"platform/links/base_{i}",
                RigidBody(parent=Path("platform/links/anchor"), pose=base),
            ),
        )
        m.append(
            f"end {i}",
            Create(
                f"platform/links/end_{i}",
                RigidBody(parent=Path(f"platform/links/base_{i}"), pose=end),
            ),
        )
        m.append(f"range {i}", SetConstraint(f"platform/limits/actuator_{i}", *ACTUATOR, length))
        ends[i] = (length, base, end)
    top = km.rotation_y(-pitch) @ km.rotation_x(roll) @ km.translation(0, 0, 0.05)
    m.append(
        "top",
        Create("platform/links/top", RigidBody(parent=Path("platform/links/anchor"), pose=top)),
    )

    def check() -> bool:  # the bridge ends stay at the bridge length from the anchor and
        for v1 in np.linspace(*ACTUATOR, 6):  # each actuator spans its base and bridge end
            for v2 in np.linspace(*ACTUATOR, 6):
                state = {l1: v1, l2: v2}
                for length, base, end in ends.values():
                    e = _numeric(end, state)[:3, 3]
                    b = _numeric(base, state)[:3, 3]
                    if abs(np.linalg.norm(e) - BRIDGE) > 1e-12:
                        return False
                    if abs(np.linalg.norm(e - b) - state[length]) > 1e-12:
                        return False
        return True

    return m, {l1: 0.12, l2: 0.14}, check


def faucet() -> tuple[Model, dict, Callable[[], bool]]:
    """A single-lever mixer tap: lifting the lever sets the flow, turning it the
    temperature — two separate expressions of the two handle angles (eq. 4.10–4.11)."""
    lift, turn = km.Position("faucet/lift"), km.Position("faucet/turn")
    lift_max, turn_max, cold, hot = 0.6, 0.8, 10.0, 60.0
    flow = km.clip(lift / lift_max, 0.0, 1.0)
    temperature = cold + (hot - cold) * (km.clip(turn, -turn_max, turn_max) + turn_max) / (
        2 * turn_max
    )
    m = Model()
    m.append("create", Create("faucet", {"links": {}, "flow": flow, "temperature": temperature}))
    m.append("base", Create("faucet/links/base", RigidBody(visuals=_looks("faucet_base.obj"))))
    m.append(
        "handle",
        Create(
            "faucet/links/handle",
            RigidBody(
                parent=Path("faucet/links/base"),
                # on top of the base's column (the thesis' T(0, -0.006, 0.118)); the
                # lever points along -y, above the spout: lifting it turns about x
                pose=km.translation(0, -0.006, 0.118) @ km.rotation_z(turn) @ km.rotation_x(-lift),
                visuals=_looks("faucet_handle.obj"),
            ),
        ),
    )

    def check() -> bool:
        f, t = m.get("faucet/flow"), m.get("faucet/temperature")
        separate = km.free_symbols(f) == {lift} and km.free_symbols(t) == {turn}
        full = float(km.subs(f, {lift: lift_max})) == 1.0
        warm = abs(float(km.subs(t, {turn: 0.0})) - (cold + hot) / 2) < 1e-12
        return separate and full and warm

    return m, {lift: 0.4, turn: 0.3}, check


EXAMPLES = [
    Example("fetch_chain", "kinematic chain", True, True, fetch_chain),
    Example("fetch_tree", "kinematic tree", True, True, fetch_tree),
    Example("gripper_mimic", "linear dependency (mimic)", True, True, gripper_mimic),
    Example("fetch_diffdrive", "differential drive", False, True, fetch_diffdrive),
    Example("pr2", "large robot (PR2)", True, True, pr2),
    Example("crank_slider", "non-linear coupling (crank-slider)", False, True, crank_slider),
    Example("locked_door", "state-dependent lock (door and handle)", False, True, locked_door),
    Example("screw_ball", "screw and ball joints", False, True, screw_and_ball),
    Example("platform", "two-actuator pitch/roll platform", False, True, platform),
    Example("faucet", "faucet: flow and temperature expressions", False, True, faucet),
    Example("four_bar", "kinematic loop (four-bar)", False, False, four_bar),
]


def _symbols(pose: Any) -> frozenset[km.Symbol]:
    return km.free_symbols(pose) if km.is_symbolic(pose) else frozenset()


def _numeric(pose: Any, state: dict) -> np.ndarray:
    if not km.is_symbolic(pose):
        return np.asarray(pose, dtype=float)
    e = km.as_expr(pose)
    return km.subs(e, {s: state.get(s, 0.0) for s in km.free_symbols(e)}).to_numpy()


_MESHES: dict[str, tuple[np.ndarray, np.ndarray] | None] = {}
_MAX_FACES = 1500  # per mesh in a picture


def _mesh(filename: str) -> tuple[np.ndarray, np.ndarray] | None:
    if filename not in _MESHES:
        try:
            import trimesh

            mesh: Any = trimesh.load(filename, force="mesh", process=False)
            faces = np.asarray(mesh.faces)
            step = max(1, len(faces) // _MAX_FACES)
            _MESHES[filename] = (np.asarray(mesh.vertices, dtype=float), faces[::step])
        except Exception:  # a picture without an unreadable mesh is still a picture
            _MESHES[filename] = None
    return _MESHES[filename]


def _draw_visuals(
    ax: Any,
    body: RigidBody,
    pose: np.ndarray,
    *,
    color: str = "tab:gray",
    alpha: float = 0.35,
    within: tuple[np.ndarray, np.ndarray] | None = None,
) -> list[np.ndarray]:
    """Draw a body's visual meshes at ``pose`` (those reaching into the box ``within``)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    drawn = []
    for shape in body.visuals:
        geometry = shape.geometry
        if not isinstance(geometry, Mesh):
            continue
        loaded = _mesh(geometry.filename)
        if loaded is None:
            continue
        vertices, faces = loaded
        t = pose @ np.asarray(shape.T_link_shape)
        world = (vertices * np.asarray(geometry.scale)) @ t[:3, :3].T + t[:3, 3]
        if within is not None and (
            np.any(world.max(axis=0) < within[0]) or np.any(world.min(axis=0) > within[1])
        ):
            continue
        ax.add_collection3d(
            Poly3DCollection(world[faces], alpha=alpha, facecolor=color, edgecolor="none")
        )
        drawn.append(world)
    return drawn


def render(
    model: Model,
    state: dict,
    out: FilePath,
    title: str,
    *,
    meshes: bool = True,
    decorate: Callable[[Any, Model, dict], str] | None = None,
) -> FilePath:
    """Draw the visual meshes, every frame's origin and a line to its parent (3-D,
    offscreen); ``decorate(ax, model, state)`` adds to the picture and returns a caption."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    found = frames(model)
    poses = {p: _numeric(f.pose, state) for p, f in found.items()}
    origin = {p: t[:3, 3] for p, t in poses.items()}
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")
    extent = [np.array(list(origin.values())) if origin else np.zeros((1, 3))]
    if meshes:
        for p, f in found.items():
            if isinstance(f, RigidBody):
                extent += _draw_visuals(ax, f, poses[p])
    for p, f in found.items():
        if f.parent is not None and f.parent in origin:
            a, b = origin[f.parent], origin[p]
            ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], color="tab:blue")
    pts = extent[0]
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=8, color="tab:orange")
    allpts = np.vstack(extent)
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 0.05)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel("x [m]", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.set_zlabel("z [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    caption = decorate(ax, model, state) if decorate is not None else ""
    ax.set_title(f"{title}\n{caption}" if caption else title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def main(outdir: str | FilePath = "gallery", *, only: list[str] | None = None) -> dict:
    """Build, check and draw every example; write ``table_4_1.md``."""
    outdir = FilePath(outdir)
    unknown = sorted(set(only or ()) - {ex.name for ex in EXAMPLES})
    if unknown:
        raise KineverseError(
            f"no gallery example {', '.join(map(repr, unknown))}; there are: "
            f"{', '.join(ex.name for ex in EXAMPLES)}"
        )
    rows, results = [], {}
    for ex in EXAMPLES:
        if only and ex.name not in only:
            continue
        model, state, check = ex.build()
        ok = bool(check())
        picture = render(
            model,
            state,
            outdir / f"{ex.name}.png",
            ex.capability,
            decorate=DECORATIONS.get(ex.name),
        )
        results[ex.name] = {"check": ok, "picture": str(picture)}
        mark = {True: "✓", False: "✗"}
        rows.append(
            f"| {ex.capability} | {mark[ex.urdf]} | {mark[ex.thesis]} | {mark[ok]} | `{ex.name}` |"
        )
    table = (
        "| capability | URDF | thesis | Kineverse (checked) | example |\n"
        "|---|---|---|---|---|\n" + "\n".join(rows) + "\n"
    )
    (outdir / "table_4_1.md").write_text(table)
    return {"examples": results, "table": str(outdir / "table_4_1.md")}
