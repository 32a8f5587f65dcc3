"""The gallery's mechanisms as estimation scenes, in closed form with the gallery's
dimensions: the screw (nut on a thread, pitch 0.01 m/rad), the crank-slider (its piston),
the ball joint (3 DoF) and the four-bar linkage (its coupler).

The crank-slider and the four-bar are closed chains: four parts, four joints, so a
spanning tree holds three of them and the fourth closes the loop. Every joint is scored
as a pair; a tree edge is right when it is one of the joints (any three of the four).
The pairs across the loop are 1-DoF paths that no joint family describes: the piston
relative to the crank, the rod relative to the base, the coupler relative to the ground
(all planar motions, which the planar family describes too, with two DoF to spare)."""

from __future__ import annotations

import numpy as np

from . import fourbar
from ._estimation_truth import Relation, Scene, strokes
from ._gallery_mechanisms import CRANK_R, ROD_D

__all__ = ["FEATURED", "SCREW_PITCH", "hinge", "mechanisms"]

SCREW_PITCH = 0.01  # m/rad, the gallery's screw
#: the featured pair of each mechanism (the nut, the piston driven through the
#: crank, the ball's 3 DoF, the coupler)
FEATURED = {"screw": "base-nut", "crank_slider": "crank-piston", "ball": "base-ball",
            "four_bar": "ground-coupler"}  # fmt: skip
#: the crank-slider's crank turns this many revolutions (an engine's motion), 2 · steps
#: observations each: the rod–piston pin turns only ±19.5° (crank 5 cm, rod 15 cm), and
#: one revolution at 10 mm + 5° leaves it within the noise in most observations
CRANK_TURNS = 2
_Y, _Z = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
_O = np.zeros(3)


def _rot(axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n, 4, 4) rotations by q about a unit axis through the origin."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    out = np.tile(np.eye(4), (len(q), 1, 1))
    out[:, :3, :3] += np.sin(q)[:, None, None] * K + (1 - np.cos(q))[:, None, None] * (K @ K)
    return out


def _move(T: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """Translations (n, 3) applied before the (n, 4, 4) transforms T: Trans(xyz) · T."""
    out = T.copy()
    out[:, :3, 3] += xyz
    return out


def _still(n: int) -> np.ndarray:
    return np.tile(np.eye(4), (n, 1, 1))


def _revolute(a, b, axis, point_a, point_b, values, evaluated=True) -> Relation:
    return Relation(a, b, "revolute", axis, point_a, axis, point_b, 0.0, values, evaluated)


def screw(steps: int) -> Scene:
    q = strokes(2 * steps, 0.0, 4 * np.pi)  # two turns in and out: 12.6 cm of travel
    nut = _move(_rot(_Z, q), np.outer(SCREW_PITCH * q, _Z))
    rel = Relation("base", "nut", "screw", _Z, _O, _Z, _O, SCREW_PITCH, q, True)
    return Scene("screw", "mechanisms", {"base": _still(len(q)), "nut": nut}, "base",
                 {frozenset(("base", "nut")): rel})  # fmt: skip


def crank_slider(steps: int) -> Scene:
    theta = np.linspace(0.0, CRANK_TURNS * 2 * np.pi, CRANK_TURNS * 2 * steps)
    pin = np.stack([CRANK_R * np.sin(theta), 0 * theta, CRANK_R * np.cos(theta)], axis=1)
    height = CRANK_R * np.cos(theta) + np.sqrt(ROD_D**2 - (CRANK_R * np.sin(theta)) ** 2)
    tilt = np.arctan2(-pin[:, 0], height - pin[:, 2])
    n = len(theta)
    poses = {
        "base": _still(n),
        "crank": _rot(_Y, theta),
        "rod": _move(_rot(_Y, tilt), pin),
        "piston": _move(_still(n), np.outer(height, _Z)),
    }
    top = np.array([0.0, 0.0, ROD_D])
    relations = [
        _revolute("base", "crank", _Y, _O, _O, theta),
        _revolute("crank", "rod", _Y, np.array([0, 0, CRANK_R]), _O, tilt - theta),
        _revolute("rod", "piston", _Y, top, _O, -tilt),
        Relation("base", "piston", "prismatic", _Z, None, _Z, None, 0.0, height, True),
        Relation("crank", "piston", "path", values=theta, evaluated=True, planar=True),
        Relation("base", "rod", "path", values=theta, evaluated=True, planar=True),
    ]
    return Scene("crank_slider", "mechanisms", poses, "base",
                 {frozenset((r.a, r.b)): r for r in relations})  # fmt: skip


def ball(steps: int) -> Scene:
    """The ball joint at (0.3, 0, 0) wobbling in all three DoF at once."""
    t = np.linspace(0, 2 * np.pi, 2 * steps)
    ball = _rot(np.array([1.0, 0, 0]), 0.5 * np.sin(t))
    ball = ball @ _rot(_Y, 0.5 * np.sin(2 * t + 1)) @ _rot(_Z, 0.6 * np.sin(3 * t))
    ball = _move(ball, np.array([0.3, 0.0, 0.0]))
    centre = np.array([0.3, 0.0, 0.0])
    rel = Relation("base", "ball", "spherical", None, centre, None, _O, evaluated=True)
    return Scene("ball", "mechanisms", {"base": _still(len(t)), "ball": ball}, "base",
                 {frozenset(("base", "ball")): rel})  # fmt: skip


def four_bar(steps: int) -> Scene:
    rows = fourbar.sweep(steps)  # θ over one revolution, φ and ψ closing the loop
    rows = np.concatenate([rows, rows[::-1]])
    theta, phi, psi = rows[:, 0], rows[:, 1], rows[:, 2]
    crank = _rot(_Z, theta) @ _move(_still(len(theta)), np.array([fourbar.CRANK, 0, 0]))
    coupler = crank @ _rot(_Z, phi) @ _move(_still(len(theta)), np.array([fourbar.COUPLER, 0, 0]))
    rocker = _move(_rot(_Z, psi) @ _move(_still(len(theta)), np.array([fourbar.ROCKER, 0, 0])),
                   np.array([fourbar.GROUND, 0, 0]))  # fmt: skip
    poses = {"ground": _still(len(theta)), "crank": crank, "coupler": coupler, "rocker": rocker}
    c = np.array([fourbar.GROUND, 0, 0])
    relations = [
        _revolute("ground", "crank", _Z, _O, np.array([-fourbar.CRANK, 0, 0]), theta),
        _revolute("crank", "coupler", _Z, _O, np.array([-fourbar.COUPLER, 0, 0]), phi),
        _revolute("ground", "rocker", _Z, c, np.array([-fourbar.ROCKER, 0, 0]), psi),
        _revolute("coupler", "rocker", _Z, _O, _O, psi - theta - phi),
        Relation("ground", "coupler", "path", values=theta, evaluated=True, planar=True),
        Relation("crank", "rocker", "path", values=theta, planar=True),
    ]
    return Scene("four_bar", "mechanisms", poses, "ground",
                 {frozenset((r.a, r.b)): r for r in relations})  # fmt: skip


def hinge(n: int) -> Scene:
    """A 0.8 m door on a vertical hinge opening to 1.5 rad and closing, n observations
    (the benchmark's 1-DoF edge)."""
    q = strokes(n, 0.0, 1.5)
    door = _rot(_Z, q) @ _move(_still(n), np.array([0.4, 0.0, 0.0]))
    rel = _revolute("frame", "door", _Z, _O, np.array([-0.4, 0, 0]), q)
    return Scene("hinge", "bench", {"frame": _still(n), "door": door}, "frame",
                 {frozenset(("frame", "door")): rel})  # fmt: skip


def mechanisms(steps: int = 20) -> list[Scene]:
    """The four gallery mechanisms (``steps`` sets their sampling: 2 · steps each)."""
    return [screw(steps), crank_slider(steps), ball(steps), four_bar(steps)]
