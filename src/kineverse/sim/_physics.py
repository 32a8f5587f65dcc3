"""The MuJoCo simulation of a Kineverse model: robots velocity-controlled, mobile bases
moved kinematically from their commands, passive objects moved only by contact forces."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from ..model import Model, Path, PathLike
from ._disturb import Opening, resolve_part
from ._meshes import MeshFiles
from ._mjcf import build_mjcf
from ._types import BaseDrive, MjcfScene, SceneChange, SimJoint, SimulationError

__all__ = ["Simulation"]


def _dof(name: str) -> str:
    """A DoF name from a DoF path or a symbol name (``…__position``/``…__velocity``)."""
    return name.rsplit("__", 1)[0] if "__" in name else name


class Simulation:
    """A physics simulation of the articulated objects of ``model``.

    ``robots`` (object paths) get velocity-controlled joints (:meth:`command`); their base
    joints (omni, diff drive) are integrated from the commands and set kinematically,
    the way the original's base drivers did. All other objects are passive: their joints
    are damped, limited and move only when something pushes them. Without a command for
    ``command_timeout`` s of sim time every robot velocity goes to zero. Each velocity
    actuator's gain is its joint's inertia at the start over ``response_time`` [s], so
    every joint follows its command with that time constant (within its effort limit).
    Extra keywords go to :func:`build_mjcf`. When the model changes, :meth:`build` and
    :meth:`adopt` (or :meth:`rebuild`) switch to its new scene, keeping the state of what
    persists.
    """

    def __init__(
        self,
        model: Model,
        *,
        robots: Sequence[PathLike] = (),
        objects: Sequence[PathLike] | None = None,
        command_timeout: float = 0.5,
        response_time: float = 0.02,
        **options: Any,
    ) -> None:
        self.command_timeout = float(command_timeout)
        self.response_time = float(response_time)
        self._robots, self._objects = tuple(robots), objects
        self._options = {"mesh_files": MeshFiles(), **options}
        self._velocity: dict[str, float] = {}
        self._last_command = -np.inf
        self._base_pose: dict[str, np.ndarray] = {}
        self._openings: list[Opening] = []
        self._active: list[tuple[Opening, float, float]] = []  # opening, start q, start t
        self.commands_received = 0
        self.instabilities = 0  # steps MuJoCo found unstable (restored, see step)
        self._warned: set[str] = set()
        self._install(self.build(model))
        mujoco.mj_forward(self.mj, self.data)

    def build(self, model: Model, **overrides: Any) -> MjcfScene:
        """The scene of ``model`` with this simulation's robots, objects and options
        (``overrides`` replace options); touches no state of the running simulation."""
        options = {"objects": self._objects, "robots": self._robots, **self._options}
        return build_mjcf(model, **(options | overrides))

    def _install(self, scene: MjcfScene) -> None:
        self.scene = scene
        self.mj = mujoco.MjModel.from_xml_string(scene.xml, scene.assets)
        self.data = mujoco.MjData(self.mj)
        self.joints: dict[str, SimJoint] = scene.joints
        self.bases: dict[str, BaseDrive] = scene.bases
        self.robots = scene.robots
        self._qadr = {n: int(self.mj.joint(n).qposadr[0]) for n in self.joints}
        self._vadr = {n: int(self.mj.joint(n).dofadr[0]) for n in self.joints}
        self._actuator = {
            n: int(self.mj.actuator(n).id) for n, j in self.joints.items() if j.actuated
        }
        mujoco.mj_setConst(self.mj, self.data)
        for dof, act in self._actuator.items():  # kv = M_jj / τ: same response everywhere
            kv = float(self.mj.dof_M0[self._vadr[dof]]) / self.response_time
            self.mj.actuator_gainprm[act, 0] = kv
            self.mj.actuator_biasprm[act, 2] = -kv
        self._base_inputs = {i: b for b in self.bases.values() for i in b.inputs}
        self._base_pose = {b: self._base_pose.get(b, np.zeros(3)) for b in self.bases}
        self._base_velocity = {b: np.zeros(3) for b in self.bases}

    def adopt(self, scene: MjcfScene) -> SceneChange:
        """Switch to a rebuilt ``scene`` (from :meth:`build`, e.g. after the model
        changed), keeping the state of what persists: time, q and q̇ of every DoF of the
        same name, the bases' poses, the robots' last commands, pending and running
        openings. New DoF start at 0 and at rest; a DoF whose new limits exclude its q is
        pushed back by its limit. Returns what changed."""
        old_objects, old_joints = set(self.scene.objects), set(self.joints)
        q, v, t = self.positions(), self.velocities(), self.time
        self._install(scene)
        self.data.time = t
        for name in self.joints.keys() & q.keys():
            self.data.qpos[self._qadr[name]] = q[name]
            self.data.qvel[self._vadr[name]] = v[name]
        keep = set(self._actuator) | set(self._base_inputs)
        self._velocity = {d: x for d, x in self._velocity.items() if d in keep}
        self._openings = [o for o in self._openings if o.part in self.joints]
        self._active = [a for a in self._active if a[0].part in self.joints]
        mujoco.mj_forward(self.mj, self.data)
        objects, joints = set(scene.objects), set(self.joints)
        return SceneChange(
            added=tuple(str(o) for o in scene.objects if o not in old_objects),
            removed=tuple(sorted(str(o) for o in old_objects - objects)),
            added_dofs=tuple(n for n in self.joints if n not in old_joints),
            removed_dofs=tuple(sorted(old_joints - joints)),
            time=t,
        )

    def rebuild(self, model: Model) -> SceneChange:
        """:meth:`adopt` the scene of ``model`` now."""
        return self.adopt(self.build(model))

    # -- what is simulated -----------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.mj.opt.timestep)

    def robot_dofs(self) -> list[str]:
        """The robots' DoF names: joints (incl. mimic), base x, y, θ."""
        return [n for n, j in self.joints.items() if j.object in self.robots]

    def parts(self) -> list[SimJoint]:
        """The passive objects' DoF."""
        return [j for j in self.joints.values() if j.object not in self.robots]

    # -- state ---------------------------------------------------------------------------------
    def positions(self, names: Iterable[str] | None = None) -> dict[str, float]:
        """q by DoF name (all DoF by default)."""
        qpos = self.data.qpos
        return {n: float(qpos[self._qadr[n]]) for n in (self.joints if names is None else names)}

    def velocities(self, names: Iterable[str] | None = None) -> dict[str, float]:
        qvel = self.data.qvel
        return {n: float(qvel[self._vadr[n]]) for n in (self.joints if names is None else names)}

    def set_positions(self, values: Mapping[str, float]) -> None:
        """Set q of DoF (by DoF or symbol name) at rest, e.g. a robot's start pose."""
        for name, value in values.items():
            dof = self._known(_dof(name))
            self.data.qpos[self._qadr[dof]] = float(value)
            self.data.qvel[self._vadr[dof]] = 0.0
            for b in self.bases.values():
                if dof in b.dofs:
                    self._base_pose[b.joint][b.dofs.index(dof)] = float(value)
        for dof, (leader, multiplier, offset) in self.scene.mimics.items():
            q = offset + multiplier * self.data.qpos[self._qadr[leader]]
            self.data.qpos[self._qadr[dof]] = q
        mujoco.mj_forward(self.mj, self.data)

    def _known(self, dof: str) -> str:
        if dof not in self.joints:
            raise SimulationError(f"the simulation has no DoF {dof!r}")
        return dof

    def body_pose(self, path: PathLike) -> np.ndarray:
        """T_world_body of a link (by its model path)."""
        body = self.mj.body(str(Path(path)))
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[body.id].reshape(3, 3)
        T[:3, 3] = self.data.xpos[body.id]
        return T

    def link_poses(self, objects: Iterable[PathLike]) -> dict[str, np.ndarray]:
        """T_world_link of every link of ``objects`` by link path."""
        prefixes = tuple(f"{Path(o)}/links/" for o in objects)
        out = {}
        for i in range(1, self.mj.nbody):
            name = self.mj.body(i).name
            if name.startswith(prefixes):
                T = np.eye(4)
                T[:3, :3] = self.data.xmat[i].reshape(3, 3)
                T[:3, 3] = self.data.xpos[i]
                out[name] = T
        return out

    # -- commands ------------------------------------------------------------------------------
    def command(self, velocities: Mapping[str, float]) -> None:
        """Joint and base velocities by DoF (or velocity symbol) name; the robots' other
        DoF keep their last command. Base inputs: omni ``<base>/x, y, theta`` in the
        parent frame, diff drive ``<base>/wheel_left, wheel_right`` [rad/s]."""
        for name, value in velocities.items():
            dof = _dof(name)
            if dof in self._actuator or dof in self._base_inputs:
                if np.isfinite(value):
                    self._velocity[dof] = float(value)
            elif dof not in self._warned:
                self._warned.add(dof)
                warnings.warn(
                    f"ignoring a command for {dof!r}: not a velocity-controlled DoF",
                    RuntimeWarning,
                    stacklevel=2,
                )
        self._last_command = self.time
        self.commands_received += 1

    def _apply_commands(self) -> None:
        if self.time - self._last_command > self.command_timeout:
            self._velocity.clear()  # watchdog: no commands, no motion
        ctrl = self.data.ctrl
        ctrl[:] = 0.0
        for dof, act in self._actuator.items():
            v = self._velocity.get(dof, 0.0)
            limit = self.joints[dof].velocity_limit
            ctrl[act] = float(np.clip(v, -limit, limit)) if limit else v
        dt = self.timestep
        for b in self.bases.values():
            pose, vel = self._base_pose[b.joint], self._base_velocity[b.joint]
            vel[:] = self._base_twist(b, pose[2])
            pose += vel * dt
            for k, dof in enumerate(b.dofs):
                self.data.qpos[self._qadr[dof]] = pose[k]
                self.data.qvel[self._vadr[dof]] = vel[k]

    def _base_twist(self, b: BaseDrive, theta: float) -> np.ndarray:
        """(ẋ, ẏ, θ̇) in the parent frame, within the base's speed limits."""
        if b.kind == "omni":
            v = np.array([self._velocity.get(d, 0.0) for d in b.dofs])
            speed = float(np.hypot(v[0], v[1]))
            if b.linear_speed and speed > b.linear_speed:
                v[:2] *= b.linear_speed / speed
            if b.angular_speed:
                v[2] = np.clip(v[2], -b.angular_speed, b.angular_speed)
            return v
        wl, wr = (self._velocity.get(i, 0.0) for i in b.inputs)
        if b.wheel_speed:
            wl, wr = np.clip([wl, wr], -b.wheel_speed, b.wheel_speed)
        forward = b.wheel_radius / 2 * (wl + wr)
        turn = b.wheel_radius / b.wheel_separation * (wr - wl)
        return np.array([forward * np.cos(theta), forward * np.sin(theta), turn])

    # -- disturbances --------------------------------------------------------------------------
    def schedule(self, openings: Iterable[Opening]) -> list[Opening]:
        """Open parts at given times; returns the openings with their parts resolved."""
        parts = self.parts()
        resolved = [Opening(resolve_part(o.part, parts).name, o.q, o.t, o.ramp) for o in openings]
        self._openings = sorted(self._openings + resolved, key=lambda o: o.t)
        return resolved

    def _apply_openings(self) -> None:
        t = self.time
        while self._openings and self._openings[0].t <= t:
            o = self._openings.pop(0)
            self._active.append((o, float(self.data.qpos[self._qadr[o.part]]), t))
        still = []
        for o, q0, t0 in self._active:
            s = 1.0 if o.ramp <= 0 else min(1.0, (t - t0) / o.ramp)
            self.data.qpos[self._qadr[o.part]] = q0 + s * (o.q - q0)
            self.data.qvel[self._vadr[o.part]] = 0.0 if s >= 1 else (o.q - q0) / o.ramp
            if s < 1:
                still.append((o, q0, t0))
        self._active = still

    # -- stepping ------------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance by ``n`` physics steps. Where MuJoCo finds the simulation unstable
        (NaN, Inf or huge accelerations) it resets it — time and every joint back to the
        start; instead, the state at the start of this call is restored at rest (bases
        included, joints clipped into their limits, the robots' commands cleared until
        the next one) and time goes on: counted in :attr:`instabilities`, warned once."""
        data = self.data
        qpos, bases = data.qpos.copy(), {b: p.copy() for b, p in self._base_pose.items()}
        end = data.time + int(n) * self.timestep
        for _ in range(int(n)):
            t = data.time
            self._apply_openings()
            self._apply_commands()
            mujoco.mj_step(self.mj, data)
            if data.time < t:  # MuJoCo's reset
                self._recover(t, qpos, bases, end)
                break
        for b in self.bases.values():  # contacts never move a kinematic base
            for k, dof in enumerate(b.dofs):
                self.data.qpos[self._qadr[dof]] = self._base_pose[b.joint][k]
        mujoco.mj_kinematics(self.mj, self.data)

    def _recover(
        self, t: float, qpos: np.ndarray, bases: dict[str, np.ndarray], end: float
    ) -> None:
        self.instabilities += 1
        if self.instabilities == 1:
            warnings.warn(
                f"sim: MuJoCo found the simulation unstable at t = {t:.3f} s; the state "
                "before was restored at rest (counted in instabilities)",
                RuntimeWarning,
                stacklevel=3,
            )
        self.data.qpos[:] = qpos
        for name, j in self.joints.items():  # a blow-up may have begun before
            lo = -np.inf if j.lower is None else j.lower
            hi = np.inf if j.upper is None else j.upper
            self.data.qpos[self._qadr[name]] = np.clip(self.data.qpos[self._qadr[name]], lo, hi)
        self.data.qvel[:] = 0.0
        self._base_pose = bases
        self._velocity.clear()
        self.data.time = end
        mujoco.mj_forward(self.mj, self.data)

    def advance(self, seconds: float) -> None:
        """Advance by ``seconds`` of sim time (whole steps)."""
        self.step(max(1, round(seconds / self.timestep)))
