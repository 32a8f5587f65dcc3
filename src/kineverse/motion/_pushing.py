"""A closed-loop pushing controller (thesis §4.2.3): a robot link closes an object's DoF.

It knows nothing of drawers or doors: the model supplies the DoF's bodies and their pose
expressions, the collision scene the contact points, the contact model the rows.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..kinematics import DiffDriveJoint, bodies_moving_with, frame_symbols
from ..model import Model, Path, PathLike
from ._avoidance_options import AvoidanceOptions
from ._contact import Navigation, contact_model, surface_shift
from ._limits import position_limits
from ._pushing_problem import PushResult, push_goals, push_offline, robot_problem
from ._qp import QPController

__all__ = ["PushResult", "PushingController"]


class PushingController:
    """Drives ``target`` (a position symbol of an object) to ``goal`` by pushing with
    ``contact_link``; ``step(state, dt)`` returns velocity commands for a state measured
    outside (a simulator, a robot) or integrated offline.

    Args:
        model: robot and object in one model; ``scene``: its collision scene.
        robot: the robot's path (its joints' symbols are controlled, or ``joints``).
        contact_link: the robot link that pushes.
        target: the object's DoF (its velocity becomes a controlled value, thesis §4.2.3).
        base: the robot's base joint path (omni: ẋ, ẏ, θ̇ controlled, ‖(ẋ, ẏ)‖ ≤ v as an
            8-gon; differential drive: the wheel velocities, weighted ``wheel_weight``).
        camera / camera_axis: a link to keep looking at the object, its view axis.
        bodies: the object's bodies the contact may use (default: all moving with target).
        navigation: ``"cross"`` (eq. 4.30), ``"linear"`` or ``"cubic"``.
        threshold / offset / keep_contact / follow_rate: see
            :func:`~kineverse.motion.contact_model` (a closed loop on measured states wants
            a ``follow_rate``, e.g. 1/s).
        hold_navigation: in contact, aim at the contact point itself (no tangential shift,
            :meth:`~kineverse.motion.ContactModel.navigation`); default: on for a
            differential-drive base (its end effector otherwise oscillates as the normal
            tilts), off for the others.
        ki_reach / ki_close: integral gains [1/s²] of the reach and close goals (the
            original's 0.01 per 0.1 s iteration is 0.1).
        closed_tolerance: |x − goal| below which the object counts as closed.
        normal_smoothing: in contact, the weight of the previous normal in the one used
            (0: the measured normal, as the thesis); the gap is measured along it.
        reach_integral_in_contact: keep integrating the reach goal in contact (as the
            thesis); False (default) resets it there (anti-windup).
        contact_correction: the target's value in a state comes from an estimate that
            lags or is noisy (a tracker) while the robot's joints are measured: where the
            contact link is inside the object, the object cannot be where estimated, so
            the target is moved along the closing direction until the link is on its
            surface (at most ``max_correction``). Without it a lagging estimate keeps
            the robot off the real object and the push crawls.
        avoid: collision-avoidance rows (:class:`~kineverse.motion.AvoidanceOptions`):
            the robot's links keep ``d_min`` from the bodies below ``avoid.against``
            (e.g. ``"kitchen"``) except the pushed part's bodies (and the contact link,
            unless ``avoid.contact_link``); default None: no rows. :attr:`avoidance`
            holds the rows (its ``pairs`` are the last cycle's).
    """

    def __init__(
        self,
        model: Model,
        scene: Any,
        *,
        robot: PathLike,
        contact_link: PathLike,
        target: km.Symbol,
        base: PathLike | None = None,
        camera: PathLike | None = None,
        camera_axis: Sequence[float] = (1.0, 0.0, 0.0),
        bodies: Sequence[PathLike] | None = None,
        joints: Sequence[km.Symbol] | None = None,
        goal: float = 0.0,
        navigation: Navigation = "cross",
        threshold: float = 0.01,
        offset: float = 0.0,
        keep_contact: bool = True,
        follow_rate: float | None = None,
        hold_navigation: bool | None = None,
        ki_reach: float = 0.1,
        ki_close: float = 0.0,
        exp_factor: float = 1.1,
        wheel_weight: float = 0.001,
        closed_tolerance: float = 0.02,
        normal_smoothing: float = 0.8,
        reach_integral_in_contact: bool = False,
        contact_correction: bool = False,
        max_correction: float = 0.05,
        avoid: AvoidanceOptions | None = None,
        solver: str = "daqp",
        backend: Any = "c",
        dt: float = 0.1,
    ) -> None:
        from ..geometry import Subworld

        self.model, self.scene, self.target, self.goal = model, scene, target, goal
        self.closed_tolerance = closed_tolerance
        self.normal_smoothing = normal_smoothing
        self.reach_integral_in_contact = reach_integral_in_contact
        self.contact_correction, self.max_correction = contact_correction, max_correction
        self._normal: np.ndarray | None = None
        self.contact_link = Path(contact_link)
        self.bodies = [Path(b) for b in (bodies or bodies_moving_with(model, [target]))]
        self.bodies = [b for b in self.bodies if b in set(scene.bodies)]
        if not self.bodies:
            raise KineverseError(f"no body with collision geometry moves with {target.name}")
        self.controlled, constraints, self.rules = robot_problem(
            model,
            scene,
            robot=robot,
            base=base,
            joints=joints,
            target=target,
            exp_factor=exp_factor,
            wheel_weight=wheel_weight,
        )
        u = [c.symbol for c in self.controlled]
        link_pose = scene.pose_expression(self.contact_link)
        object_pose = scene.pose_expression(self.bodies[0])
        self.contact = contact_model(
            link_pose,
            object_pose,
            target,
            u,
            threshold=threshold,
            offset=offset,
            keep_contact=keep_contact,
            follow_rate=follow_rate,
        )
        constraints.update(self.contact.constraints)
        if hold_navigation is None:
            hold_navigation = base is not None and isinstance(model.get(base), DiffDriveJoint)
        soft, terms, (i_reach, i_close) = push_goals(
            self.contact,
            target,
            goal,
            u,
            navigation=navigation,
            hold_navigation=hold_navigation,
            ki_reach=ki_reach,
            ki_close=ki_close,
            camera=None if camera is None else model.get(Path(camera) / "pose"),
            camera_axis=camera_axis,
            object_pose=object_pose,
        )
        self.parameters = (*self.contact.parameters, i_reach, i_close)
        self.avoidance = None
        if avoid is not None:
            ignored = self.bodies if avoid.contact_link else [*self.bodies, self.contact_link]
            self.avoidance = avoid.rows(scene, u, robot, ignored)
            constraints.update(self.avoidance.constraints)
            soft.extend(self.avoidance.soft)
        self.qp = QPController(
            self.controlled,
            constraints,
            soft,
            dt=dt,
            solver=solver,
            backend=backend,
            parameters=(*self.parameters, *(self.avoidance.parameters if self.avoidance else ())),
        )
        self._term_names = list(terms)
        args = (*self.qp.state_symbols, *self.parameters)
        self._terms = km.compile(km.vstack(list(terms.values())), args, backend=backend)
        self._along = km.compile(km.vstack([self.contact.along]), args, backend=backend)
        self.last_correction = 0.0
        self._bounds = position_limits(model, [target]).get(target.dof, (-np.inf, np.inf))
        involved = [self.contact_link, *self.bodies]
        if self.avoidance is not None:  # and every other body the rows may see
            involved += sorted((self.avoidance.bodies | self.avoidance.others) - set(involved))
        syms: set[km.Symbol] = set()
        for b in involved:
            syms |= frame_symbols(model, b)
        self._subworld = Subworld(scene, involved, sorted(syms, key=lambda s: s.name))
        self._params = np.zeros(len(self.parameters))
        self._direction: float | None = None
        self.last_terms: dict[str, float] = {}
        self.last_contact: Any = None
        self.last_geometry_seconds = 0.0  # pose update + closest points of the last step

    def reset(self) -> None:
        """Forget the integral terms and the closing direction (a new push)."""
        self._params[:] = 0.0
        self._direction = None
        self._normal = None
        self.last_terms = {}

    def closed(self, state: Mapping[km.Symbol, float]) -> bool:
        """Whether the target is within ``closed_tolerance`` of its goal."""
        return abs(state.get(self.target, 0.0) - self.goal) < self.closed_tolerance

    def step(self, state: Mapping[km.Symbol, float], dt: float) -> dict[km.Symbol, float]:
        """Velocity commands for ``state`` (positions of robot, base and target; missing
        ones count as 0; a target beyond its position limits counts as at the limit) over
        a period ``dt`` [s]: geometry query, matrices, solve.

        Raises:
            QPError: the QP could not be solved (its rows are named).
        """
        start = time.perf_counter()
        x = state.get(self.target, 0.0)
        if not self._bounds[0] <= x <= self._bounds[1]:  # measured or estimated beyond its
            x = float(np.clip(x, *self._bounds))  # limits: at the limit (else infeasible)
            state = {**state, self.target: x}
        cp = self._closest(state)
        if self._direction is None:  # fixed for the push (a sign flipping at the goal
            # would swap the side the navigation term aims at)
            far = abs(self.goal - x) >= self.closed_tolerance / 2
            self._direction = float(np.sign(self.goal - x)) if far else 0.0
        self.last_correction = 0.0
        if self.contact_correction and cp.distance < 0:
            shift = self._correction(state, cp, dt)
            if shift:
                state = {**state, self.target: x + shift}
                x, self.last_correction = x + shift, shift
                cp = self._closest(state)
        self.last_contact = cp
        rows = () if self.avoidance is None else self.avoidance.parameter_values(state, dt)
        self.last_geometry_seconds = time.perf_counter() - start
        touching = self.last_terms.get("in_contact", 0.0) > 0.5
        normal = cp.normal
        if self.normal_smoothing and touching and self._normal is not None:
            normal = self.normal_smoothing * self._normal + (1 - self.normal_smoothing) * normal
            normal = normal / np.linalg.norm(normal)
        self._normal = normal
        n = len(self.contact.parameters)
        self._params[:n] = self.contact.values(
            cp.local_a, cp.point_b, normal, self.scene.pose(self.bodies[0]), self._direction, dt
        )
        values = [state.get(s, 0.0) for s in self.qp.state_symbols]
        terms = self._terms(np.concatenate([values, self._params]))
        self.last_terms = dict(zip(self._term_names, np.ravel(terms).tolist(), strict=True))
        params = self._params if self.avoidance is None else np.concatenate([self._params, rows])
        command = self.qp.solve(state, parameters=params, dt=dt)
        if self.reach_integral_in_contact or self.last_terms["in_contact"] < 0.5:
            self._params[n] += self.last_terms["navigation"] * dt
        else:  # anti-windup: in contact the approach is done
            self._params[n] = 0.0
        self._params[n + 1] += (x - self.goal) * dt
        return command

    def _closest(self, state: Mapping[km.Symbol, float]) -> Any:
        self._subworld.update(state)
        return min(
            (self.scene.closest_points(self.contact_link, b) for b in self.bodies),
            key=lambda c: c.distance,
        )

    def _correction(self, state: Mapping[km.Symbol, float], cp: Any, dt: float) -> float:
        """The shift of the target that brings the penetrating contact link back onto
        the object's surface (:func:`~kineverse.motion.surface_shift`; 0: none)."""
        direction = float(self._direction or 0.0)
        params = self._params.copy()
        n = len(self.contact.parameters)
        params[:n] = self.contact.values(
            cp.local_a, cp.point_b, cp.normal, self.scene.pose(self.bodies[0]), direction, dt
        )
        values = [state.get(s, 0.0) for s in self.qp.state_symbols]
        along = float(np.ravel(self._along(np.concatenate([values, params])))[0])
        x = state.get(self.target, 0.0)
        return surface_shift(cp.distance, along, direction, x, self._bounds, self.max_correction)

    def at_rest(self, tolerance: float = 1e-3) -> bool:
        """Whether doing nothing was feasible in the last solve: no bound of it (box or
        row) excludes 0 by more than ``tolerance`` (the original's equilibrium test)."""
        m = self.qp.last_matrices
        low = max(m["lb"].max(), m["lA"].max(initial=-np.inf))
        high = min(m["ub"].min(), m["uA"].min(initial=np.inf))
        return bool(low <= tolerance and high >= -tolerance)

    def run(
        self,
        state: Mapping[km.Symbol, float],
        *,
        dt: float = 0.1,
        iterations: int = 500,
        on_step: Any = None,
        tolerance: float = 1e-3,
    ) -> PushResult:
        """Push offline: step, integrate, until the thesis' rule stops it — the last solve
        was at rest, or the decaying command sum a ← a/2 + u·Δt fell below ``tolerance``
        (the stopping command is not applied) — or ``iterations`` solves ran.
        ``on_step(i, state, command)`` is called after each timed iteration."""
        return push_offline(
            self, state, dt=dt, iterations=iterations, on_step=on_step, tolerance=tolerance
        )
