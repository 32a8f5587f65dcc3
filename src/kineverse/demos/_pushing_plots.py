"""Pictures of a push: the thesis' plots and the four frames of Fig. 4.26."""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import math as km
from ..kinematics import RigidBody, frames
from ._gallery_draw import draw_visuals
from ._pushing_world import World


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_part(world: World, run: Any, out: FilePath) -> FilePath:
    """Joint trajectories, distances, gaze and contact over the iterations."""
    plt = _pyplot()
    states, terms = run.states, run.terms
    x = world.target(run.part)
    moving = [
        s
        for s in sorted(states[0], key=lambda s: s.name)
        if s is not x and max(abs(st.get(s, 0.0) - states[0][s]) for st in states) > 1e-4
    ]
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    it = np.arange(len(states))
    for s in moving:
        short = s.dof.split("/")[-1].removesuffix("_joint")
        axes[0].plot(it, [st.get(s, 0.0) for st in states], label=short, lw=1)
    axes[0].set_ylabel("joint position")
    axes[0].legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=7)
    k = np.arange(1, len(terms) + 1) - 1  # terms are measured before each step
    axes[1].plot(k, [t["navigation"] for t in terms], label="navigation distance g")
    axes[1].plot(k, [t["distance"] for t in terms], label="contact gap d")
    axes[1].set_ylabel("m")
    axes[2].plot(k, [t["gaze"] for t in terms], label="gaze misalignment L", color="tab:green")
    axes[3].plot(k, [t["in_contact"] for t in terms], label="in contact c", color="tab:red")
    axes[3].plot(it, [st[x] for st in states], label=f"{run.part} DoF", color="tab:purple")
    for ax in axes[1:]:
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("iteration (Δt = 0.1 s)")
    verdict = "closed" if run.closed else "not closed"
    axes[0].set_title(f"{world.robot}: {run.part} — {verdict} after {run.iterations} iterations")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _frames(run: Any) -> list[int]:
    """Start, approach (half-way to the first contact), first contact, end."""
    contact = next((i for i, t in enumerate(run.terms) if t["in_contact"] > 0.5), None)
    last = len(run.states) - 1
    if contact is None:
        return [0, last // 3, 2 * last // 3, last]
    return [0, max(contact // 2, 1), contact + 1, last]


def _poses(world: World) -> Any:
    cache = world.__dict__.setdefault("_drawing", {})
    if "poses" not in cache:
        bodies = {p: f for p, f in frames(world.model).items() if isinstance(f, RigidBody)}
        exprs = {p: km.as_expr(f.pose) for p, f in bodies.items() if km.is_symbolic(f.pose)}
        used = sorted(set().union(*(km.free_symbols(e) for e in exprs.values())), key=str)
        f = km.compile(list(exprs.values()), used, backend="c")
        cache["poses"] = (bodies, list(exprs), used, f)
    return cache["poses"]


def four_frames(world: World, run: Any, out: FilePath) -> FilePath:
    """Fig. 4.26: robot, kitchen and the contact normal (red) at four moments."""
    plt = _pyplot()
    bodies, moving, used, f = _poses(world)
    target_bodies = {b for b in bodies if str(b).startswith("kitchen/") and _moves(world, b, run)}
    chosen = _frames(run)
    fig = plt.figure(figsize=(16, 4.4))
    titles = ("initial pose", "approach", "contact made", "end")
    handle = world.scene.pose(f"kitchen/links/{run.part}")[:3, 3]
    base = np.array([run.states[0].get(s, 0.0) for s in world.model.get(world.base).dofs()])
    centre = (handle + np.array([base[0], base[1], 0.6])) / 2
    half = max(0.65, float(np.linalg.norm(handle[:2] - base[:2])) / 2 + 0.3)
    box = (centre - half, centre + half)
    for n, (k, title) in enumerate(zip(chosen, titles, strict=True)):
        state = run.states[k]
        values = f(np.array([state.get(s, 0.0) for s in used]))
        pose = dict(zip(moving, values, strict=True))
        ax = fig.add_subplot(1, 4, n + 1, projection="3d")
        for p, body in bodies.items():
            T = pose.get(p, body.pose if not km.is_symbolic(body.pose) else None)
            if T is None:
                continue
            color = (
                "tab:orange"
                if p in target_bodies
                else ("tab:blue" if str(p).startswith(str(world.prefix)) else "tab:gray")
            )
            draw_visuals(
                ax,
                body,
                np.asarray(T, dtype=float),
                color=color,
                within=box,
                alpha=0.5 if color != "tab:gray" else 0.25,
            )
        cp = run.contacts[min(k, len(run.contacts) - 1)]
        a, b = cp.point_b, cp.point_b + 0.3 * cp.normal
        ax.plot(*zip(a, b, strict=True), color="red", lw=3, zorder=10)
        ax.scatter(*cp.point_b, color="red", s=12)
        for axis, lo, hi in zip("xyz", *box, strict=True):
            getattr(ax, f"set_{axis}lim")(lo, hi)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=22, azim=-115)
        ax.set_title(f"{title} (iteration {k})", fontsize=10)
        ax.set_axis_off()
    fig.suptitle(f"{world.robot} closing {run.part}", fontsize=11)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.9, wspace=0)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def _moves(world: World, body: Any, run: Any) -> bool:
    x = world.target(run.part)
    pose = world.model.get(body).pose
    return km.is_symbolic(pose) and x in km.free_symbols(pose)
