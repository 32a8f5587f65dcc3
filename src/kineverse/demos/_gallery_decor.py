"""What the gallery pictures add to the bare frames for some examples: the faucet's flow and
temperature, the four-bar drawn in its plane, the platform's top plate and actuators, the
differential drive's path on the floor."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .. import math as km
from ..kinematics import DiffDriveJoint, Frame
from ..model import Model
from ._gallery_draw import draw_visuals

__all__ = ["DECORATIONS"]


def _value(expr: Any, state: dict) -> Any:
    return np.asarray(km.subs(expr, {s: state.get(s, 0.0) for s in km.free_symbols(expr)}))


def _point(model: Model, path: str, state: dict) -> np.ndarray:
    frame: Frame = model.get(path)
    return _value(frame.pose, state).astype(float)[:3, 3]


def faucet(ax: Any, model: Model, state: dict) -> str:
    flow = float(_value(model.get("faucet/flow"), state).reshape(-1)[0])
    temperature = float(_value(model.get("faucet/temperature"), state).reshape(-1)[0])
    handle = model.get("faucet/links/handle")  # in colour: grey on grey hid it in the base
    draw_visuals(ax, handle, _value(handle.pose, state).astype(float), color="tab:red", alpha=0.8)
    ax.view_init(elev=20, azim=-30)  # the spout and the lever from the side
    spout = _point(model, "faucet/links/base", state) + np.array([0.0, -0.115, 0.08])  # tip
    ax.quiver(*spout, 0, 0, -0.08 * max(flow, 0.05), color="tab:cyan", linewidth=2)
    reading = f"flow {100 * flow:.0f} %, {temperature:.1f} °C"
    return f"red: handle (lift: flow, turn: temperature)\n{reading}"


def four_bar(ax: Any, model: Model, state: dict) -> str:
    ax.view_init(elev=90, azim=-90)  # the loop lies in the xy plane: look at it from above
    ax.set_zticks([])
    pts = {
        n: _point(model, f"fourbar/links/{n}", state)
        for n in ("ground", "crank", "coupler", "rocker_pivot", "rocker")
    }
    ax.plot(*np.array([pts["ground"], pts["rocker_pivot"]]).T, color="k", linewidth=3)
    for a, b in (("ground", "crank"), ("crank", "coupler"), ("rocker_pivot", "rocker")):
        ax.plot(*np.array([pts[a], pts[b]]).T, linewidth=3)
    gap = float(np.linalg.norm(pts["coupler"] - pts["rocker"]))
    return f"seen from above; loop closure gap {gap:.1e} m"


def platform(ax: Any, model: Model, state: dict) -> str:
    top = _value(model.get("platform/links/top").pose, state).astype(float)
    half = 0.05  # [m] the plate drawn around its centre
    corners = (
        np.array(
            [
                [-half, -half, 0, 1],
                [half, -half, 0, 1],
                [half, half, 0, 1],
                [-half, half, 0, 1],
                [-half, -half, 0, 1],
            ]
        )
        @ top.T
    )
    ax.plot(*corners[:, :3].T, color="tab:green", linewidth=2)
    anchor = _point(model, "platform/links/anchor", state)
    for i in (1, 2):
        base = _point(model, f"platform/links/base_{i}", state)
        end = _point(model, f"platform/links/end_{i}", state)
        ax.plot(*np.array([base, end]).T, color="tab:red", linewidth=4, alpha=0.8)
        ax.plot(*np.array([anchor, end]).T, color="tab:purple", linewidth=2)
    return "red: actuators, purple: bridges, green: the top plate"


def fetch_diffdrive(ax: Any, model: Model, state: dict) -> str:
    body = model.get("fetch/links/base_link")  # upstream lacks its visual mesh: draw the
    pose = _value(body.pose, state).astype(float)  # collision mesh in its place
    draw_visuals(ax, dataclasses.replace(body, visuals=body.collisions), pose, color="tab:blue")
    base: DiffDriveJoint = model.get("fetch/joints/base")
    wl, wr, dt = 4.0, 6.0, 0.05
    r, track = base.wheel_radius, base.wheel_separation
    path = [np.array([state.get(s, 0.0) for s in base.dofs()])]
    for _ in range(100):  # the unicycle rates of eq. 4.9 at the current heading
        px, py, th = path[-1]
        v, w = r * (wl + wr) / 2, r * (wr - wl) / track
        path.append(np.array([px + dt * v * np.cos(th), py + dt * v * np.sin(th), th + dt * w]))
    trace = np.array(path)
    ax.plot(trace[:, 0], trace[:, 1], np.zeros(len(trace)), color="tab:green", linewidth=2)
    return f"green: the base's path for ω_l={wl:g}, ω_r={wr:g} rad/s over 5 s"


DECORATIONS = {
    "faucet": faucet,
    "four_bar": four_bar,
    "platform": platform,
    "fetch_diffdrive": fetch_diffdrive,
}
