"""Estimating the articulation of observed parts: model selection per pair, structure as
a minimum spanning tree (Sturm, Stachniss and Burgard, JAIR 41, 2011)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from itertools import combinations
from typing import Any

import numpy as np

from ..errors import EstimationError
from ._ball import invert as invert_spherical
from ._consensus import values
from ._families import (
    DOFS,
    FAMILIES,
    PARAMS,
    TRUNCATION,
    FamilyFit,
    Noise,
    excess,
    fit_family,
    simplest,
)
from ._noise import pair_noise, score
from ._observations import relative_poses, validate_observations
from ._pairs import compound_pairs, moving, wild_steps

__all__ = ["Articulation", "Edge", "estimate_articulation"]

_MIN_INLIERS = 0.5
_MAX_AXIS_STD_DEG = 10.0
_MIN_MOVING = 3  # inlier observations away from the rest pose
_LATE = ("planar", "spherical", "path")  # fitted only if they could beat the 1-DoF ones' best


@dataclass(frozen=True, eq=False)
class Edge:
    """The articulation of ``child`` relative to ``parent``: the selected ``fit`` (None
    if nothing is identifiable), every family's fit by name (``candidates``),
    ``identifiable`` and, if not, the ``reason``; ``ignore``: the time steps where either
    part's own observation is an outlier (left out of :attr:`weight`)."""

    parent: str
    child: str
    fit: FamilyFit | None
    candidates: dict[str, FamilyFit]
    identifiable: bool
    reason: str = ""
    ignore: np.ndarray | None = None

    @property
    def family(self) -> str | None:
        """The selected family's name (one of :data:`FAMILIES`), None if unidentifiable."""
        return None if self.fit is None else self.fit.family

    @property
    def weight(self) -> float:
        """The edge's cost in the spanning tree: the selected fit's criterion per
        observation, over the steps not in ``ignore``. A part's outliers show in every
        pair it belongs to; counted there, they would make the part with the fewest
        the hub of the tree."""
        if self.fit is None:
            return np.inf
        fit = self.fit
        if self.ignore is None or fit.costs is None or self.ignore.all():
            return fit.bic / len(fit.values)
        keep = ~self.ignore
        return float((fit.costs[keep].sum() + fit.bic - fit.cost) / keep.sum())


@dataclass(frozen=True, eq=False)
class Articulation:
    """The estimated kinematic structure: ``root`` part, tree ``edges`` (parent before
    child, in breadth-first order from the root), and every pair's edge in ``pairs``."""

    root: str
    parts: tuple[str, ...]
    edges: tuple[Edge, ...]
    pairs: dict[tuple[str, str], Edge]
    noise: Noise

    def edge(self, child: str) -> Edge:
        """The tree edge whose child is ``child``."""
        for e in self.edges:
            if e.child == child:
                return e
        raise EstimationError(f"part {child!r} is the root or unknown", part=child)


def _doubt(fit: FamilyFit, noise: Noise) -> str:
    """Why a fit does not identify its joint ('' if it does)."""
    if fit.inliers.mean() < _MIN_INLIERS:
        return f"{fit.family} explains only {fit.inliers.mean():.0%} of the observations"
    if fit.family == "fixed":
        return ""
    rest = np.repeat(fit.offset[None], len(fit.values), axis=0)
    moved = (score(rest, fit.poses(), noise) > TRUNCATION) & fit.inliers
    if moved.sum() < _MIN_MOVING:
        return f"no significant motion for a {fit.family} joint (beyond the noise)"
    if (
        fit.family not in ("path", "spherical")
        and not fit.std.get("axis_deg", np.inf) < _MAX_AXIS_STD_DEG
    ):
        return f"the {fit.family} axis is not determined (1σ {fit.std['axis_deg']:.3g}°)"
    return ""


def _select(
    parent: str,
    child: str,
    rel: np.ndarray,
    families: Sequence[str],
    noise: Noise,
    fixed: FamilyFit | None = None,
    wild: np.ndarray | None = None,
) -> Edge:
    """The best identifiable family of a pair (``noise``: the pair's, ``fixed``: its
    fixed fit if already made, ``wild``: its outlier steps if known)."""
    fits: dict[str, FamilyFit] = {}
    if fixed is None and "fixed" in families:
        fixed = fit_family("fixed", rel, noise)
    rest = None if fixed is None else fixed.offset
    late = [f for f in families if f in _LATE]
    for family in [f for f in families if f not in _LATE] + late:
        if family in _LATE and fits and not _may_win(family, fits, rel, noise, wild):
            continue
        fit = fixed if family == "fixed" else fit_family(family, rel, noise, rest=rest)
        if fit is not None:
            fits[family] = fit
    if fits and _doubt(min(fits.values(), key=lambda f: f.bic), noise):
        for family in late:  # no 1-DoF family identifies the motion: try the others
            if family not in fits and (fit := fit_family(family, rel, noise, rest=rest)):
                fits[family] = fit
    if not fits:
        reason = "no family shows enough motion to fit"
        return Edge(parent, child, None, {}, False, reason, wild)
    # the lowest criterion (with the rules of `simplest`) among the families that identify
    # a joint: a fit whose axis the data leave open gives way to the next, one without
    # significant motion to the fixed
    ranked = sorted(fits.values(), key=lambda f: f.bic)
    first = simplest(ranked[0], fits)
    for fit in [first, *(f for f in ranked if f is not first)]:
        if not _doubt(fit, noise):
            return Edge(parent, child, fit, fits, True, "", wild)
    why = _doubt(ranked[0], noise)
    return Edge(parent, child, None, fits, False, f"{parent} -> {child}: {why}", wild)


def _may_win(
    family: str,
    fits: Mapping[str, FamilyFit],
    rel: np.ndarray,
    noise: Noise,
    wild: np.ndarray | None,
) -> bool:
    """Whether ``family`` (planar, spherical or path) could beat the best 1-DoF fit so far. It pays
    Δk · log n more in the BIC (gaining at most ~1 per extra parameter on inliers, the
    noise), Δd · log n for each moving observation the best fit explains, and gains at
    most ``TRUNCATION`` per observation that moves but the best fit leaves an outlier
    next to another such (not counting ``wild`` steps, outliers of a part) and at most
    the best fit's :func:`~._families.excess` on its inliers."""
    best = min(fits.values(), key=lambda f: f.bic)
    motion = moving(rel, best.offset if best.family != "path" else best.poses()[0], noise, wild)
    if wild is not None:
        motion &= ~wild
    missed = motion & ~best.inliers
    # a family that fails to explain a motion misses stretches of it; isolated misses are
    # the noise's tail (the tracker's noise model puts ~2 % of clean poses past the gate)
    unexplained = int((missed & (np.r_[missed[1:], False] | np.r_[False, missed[:-1]])).sum())
    explained = int((motion & best.inliers).sum())
    log_n = float(np.log(len(rel)))
    price = (PARAMS[family] - PARAMS[best.family]) * (log_n - 1)
    price += (DOFS[family] - DOFS[best.family]) * log_n * explained
    return unexplained * TRUNCATION + excess(best, rel, noise) > price


def _invert(edge: Edge) -> Edge:
    """The same articulation seen from the child: T⁻¹(q) expressed as M'(q) · F'."""
    fits = {name: _invert_fit(fit) for name, fit in edge.candidates.items()}
    fit = None if edge.fit is None else fits[edge.fit.family]
    return replace(edge, parent=edge.child, child=edge.parent, fit=fit, candidates=fits)


def _invert_fit(fit: FamilyFit) -> FamilyFit:
    if fit.family == "spherical":
        assert fit.origin is not None
        inv, centre, q = invert_spherical(fit.origin, fit.offset, fit.values)
        return replace(fit, offset=inv, origin=centre, values=q)
    inv = np.linalg.inv(fit.offset)
    axis = origin = None
    if fit.axis is not None:
        axis = -(inv[:3, :3] @ fit.axis)
    if fit.origin is not None:
        origin = inv[:3, :3] @ fit.origin + inv[:3, 3]
        origin = origin - (origin @ axis) * axis
    q = fit.values
    if fit.family == "planar":  # the plane coordinates of the inverse poses (θ flips sign)
        assert axis is not None
        q = values("planar", axis, None, 0.0, inv, np.linalg.inv(fit.poses()), None)
    if fit.family == "path":  # the same curve, inverted pose by pose
        return replace(fit, inverse=not fit.inverse)
    return replace(fit, offset=inv, values=q, axis=axis, origin=origin)


def _spanning_tree(
    parts: Sequence[str], pairs: Mapping[tuple[str, str], Edge]
) -> list[tuple[str, str]]:
    """Kruskal's minimum spanning tree over the pairs' weights (undirected)."""
    group = {p: p for p in parts}

    def find(p: str) -> str:
        while group[p] != p:
            group[p] = group[group[p]]
            p = group[p]
        return p

    chosen = []
    for a, b in sorted(pairs, key=lambda pair: pairs[pair].weight):
        ra, rb = find(a), find(b)
        if ra != rb:
            group[ra] = rb
            chosen.append((a, b))
    return chosen


def _pair_edges(
    poses: Mapping[str, np.ndarray],
    families: Sequence[str],
    noise: Noise,
    prune: bool,
    progress: bool,
) -> dict[tuple[str, str], Edge]:
    """Every pair's edge; with ``prune``, still pairs get only the fixed family and
    compound pairs none (:mod:`._pairs`)."""
    parts = tuple(poses)
    rels, noises, fixed, masks, still = {}, {}, {}, {}, set()
    wild = {p: wild_steps(poses[p], noise) for p in parts}
    for a, b in combinations(parts, 2):
        rel = relative_poses(poses[a], poses[b])
        rels[(a, b)], noises[(a, b)] = rel, pair_noise(noise, rel)
        if prune:
            fit = fit_family("fixed", rel, noises[(a, b)])
            assert fit is not None  # the fixed family always fits
            ignore = wild[a] | wild[b]
            masks[(a, b)] = moving(rel, fit.offset, noises[(a, b)], ignore)
            # still: not even two steps in a row away from the rest (a short motion, the
            # rest pose in its middle, stays clear of the nine-step median)
            if moving(rel, fit.offset, noises[(a, b)], ignore, window=3).sum() < _MIN_MOVING:
                still.add((a, b))
            fixed[(a, b)] = fit
    compound = compound_pairs(parts, masks, _MIN_MOVING) if prune else {}
    todo: Iterable[tuple[str, str]] = rels
    if progress:
        from tqdm import tqdm  # the "progress" extra

        todo = tqdm(rels, desc="fitting pairs", unit="pair")
    pairs = {}
    for a, b in todo:
        if (a, b) in compound:
            pairs[(a, b)] = Edge(a, b, None, {}, False, compound[(a, b)], wild[a] | wild[b])
            continue
        chosen = families
        if (a, b) in still:
            chosen = tuple(f for f in families if f == "fixed")
            if not chosen:
                reason = f"{a} -> {b}: no significant motion (beyond the noise)"
                pairs[(a, b)] = Edge(a, b, None, {}, False, reason, wild[a] | wild[b])
                continue
        outliers = wild[a] | wild[b]
        pairs[(a, b)] = _select(
            a, b, rels[(a, b)], chosen, noises[(a, b)], fixed.get((a, b)), outliers
        )
    return pairs


def estimate_articulation(
    observations: Mapping[str, Any],
    families: Iterable[str] = FAMILIES,
    *,
    root: str | None = None,
    noise: Noise | None = None,
    timestamps: Any = None,
    prune: bool = True,
    progress: bool = False,
) -> Articulation:
    """Estimate how observed parts move relative to each other.

    Every pair of parts gets every family fitted to its relative poses (sample consensus,
    then robust least squares), the identifiable family of the lowest criterion
    (BIC plus the family's prior, :data:`~kineverse.estimation._families.PRIOR`)
    selected (an edge that no family identifies is reported as such, with the reason);
    the structure is the minimum spanning tree over the pairs weighted by their
    selected criterion per observation, leaving out the time steps where a part's own
    observation is an outlier (it leaves the path between its neighbours in time),
    directed away from ``root``.

    Args:
        observations: part name → its poses in a common frame, (n, 4, 4) transforms or
            (n, 7) rows ``x y z qx qy qz qw``, one per time step, in time order.
        families: the candidate families, a subset of :data:`FAMILIES`.
        root: the part at the tree's root (default: the first part).
        noise: each observed pose's noise, in the part's own frame (default
            :class:`Noise`\\ ()); a pair's noise follows by :func:`pair_noise`.
        timestamps: optional times of the observations (checked: strictly increasing),
            or a mapping part → its times (checked: the same for every part).
        prune: skip the full fitting of pairs that never move (fixed) and of pairs whose
            motion is two other pairs' motions at different times (see
            :mod:`kineverse.estimation._pairs`).
        progress: show a progress bar over the pairs (tqdm, extra ``progress``).

    Returns:
        The structure; an edge that nothing explains has ``identifiable`` False.

    Raises:
        EstimationError: the observations are unusable (see
            :func:`~kineverse.estimation.validate_observations`) or a family is unknown.
    """
    families = tuple(families)
    unknown = [f for f in families if f not in FAMILIES]
    if unknown or not families:
        raise EstimationError(
            f"unknown families {unknown}: choose from {', '.join(FAMILIES)}"
            if unknown
            else "no families to fit"
        )
    noise = noise or Noise()
    poses = validate_observations(observations, timestamps)
    parts = tuple(poses)
    root = parts[0] if root is None else root
    if root not in poses:
        raise EstimationError(
            f"root {root!r} is not an observed part: {', '.join(parts)}", part=root
        )
    pairs = _pair_edges(poses, families, noise, prune, progress)
    tree = _spanning_tree(parts, pairs)
    edges, reached, frontier = [], {root}, [root]
    while frontier:
        here = frontier.pop(0)
        for a, b in tree:
            if here in (a, b) and (b if a == here else a) not in reached:
                edge = pairs[(a, b)] if a == here else _invert(pairs[(a, b)])
                edges.append(edge)
                reached.add(edge.child)
                frontier.append(edge.child)
    return Articulation(root, parts, tuple(edges), pairs, noise)
