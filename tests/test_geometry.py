"""The coal scene: analytic primitives, meshes, the grasping cases, sync, PR2 in the kitchen."""

import warnings

import numpy as np
import pytest
import trimesh

import kineverse.math as km
from kineverse.errors import GeometryError
from kineverse.geometry import CollisionScene
from kineverse.kinematics import (
    Box,
    Capsule,
    Cylinder,
    ForwardKinematics,
    Mesh,
    RigidBody,
    Shape,
    Sphere,
    load_urdf,
)
from kineverse.model import Create, Model, Remove, Set
from robots import DATA, URDFS

x, y = km.Position("obj/x"), km.Position("obj/y")


def two_bodies(geom_a, geom_b, *, modes=None):
    m = Model()
    m.append("world", Create("world", {}))
    m.append(
        "a", Create("world/a", RigidBody(pose=km.translation(x, y, 0), collisions=(Shape(geom_a),)))
    )
    m.append("b", Create("world/b", RigidBody(collisions=(Shape(geom_b),))))
    return m, CollisionScene(m, mesh_modes=modes)


@pytest.mark.parametrize(
    "geom_a,geom_b,offset,expected,pa,pb",
    [  # a at (offset, 0, 0), b at the origin; witness points on the x axis
        (Sphere(0.5), Box((2, 2, 2)), 3.0, 1.5, 2.5, 1.0),
        (Sphere(0.5), Box((2, 2, 2)), 1.2, -0.3, 0.7, 1.0),
        (Sphere(0.3), Sphere(0.2), 1.0, 0.5, 0.7, 0.2),
        (Sphere(0.3), Sphere(0.2), 0.4, -0.1, 0.1, 0.2),
        (Sphere(0.25), Cylinder(0.5, 2.0), 2.0, 1.25, 1.75, 0.5),
        (Box((1, 1, 1)), Box((2, 2, 2)), 2.0, 0.5, 1.5, 1.0),
        (Box((1, 1, 1)), Box((2, 2, 2)), 1.25, -0.25, 0.75, 1.0),
        (Capsule(0.1, 1.0), Sphere(0.2), 0.5, 0.2, 0.4, 0.2),
    ],
)
def test_analytic_primitives(geom_a, geom_b, offset, expected, pa, pb):
    _, scene = two_bodies(geom_a, geom_b)
    scene.update({x: offset, y: 0.0})
    cp = scene.closest_points("world/a", "world/b")
    assert cp.distance == pytest.approx(expected, abs=1e-9)
    np.testing.assert_allclose(cp.normal, [1, 0, 0], atol=1e-9)  # from b to a
    assert cp.point_a[0] == pytest.approx(pa, abs=1e-9)
    assert cp.point_b[0] == pytest.approx(pb, abs=1e-9)
    np.testing.assert_allclose(cp.local_a, cp.point_a - [offset, 0, 0], atol=1e-12)
    if expected < 0:
        (contact,) = scene.contacts("world/a", "world/b")[:1]
        assert contact.depth == pytest.approx(-expected, abs=1e-9)
        np.testing.assert_allclose(contact.normal, [1, 0, 0], atol=1e-9)
    else:
        assert scene.contacts("world/a", "world/b") == []


HANDLE = DATA / "iai_kitchen/meshes/handles/Handle80.obj"
DRAWER = DATA / "iai_kitchen/meshes/drawers/Drawer_80_14.obj"


@pytest.mark.parametrize("mode", ["bvh", "hull"])
def test_mesh_witness_points_lie_on_the_mesh_surface(mode):
    mesh = Mesh(str(HANDLE))
    _, scene = two_bodies(Sphere(0.01), mesh, modes={"world/b": mode})
    surface = trimesh.load(HANDLE, force="mesh")
    for px, py in [(-0.1, 0.0), (0.05, 0.2), (-0.02, -0.5), (0.03, 0.36)]:
        scene.update({x: px, y: py})
        cp = scene.closest_points("world/a", "world/b")
        if mode == "bvh":
            _, dist, _ = surface.nearest.on_surface(cp.point_b[None])
            assert dist[0] <= 1e-6
        else:
            hull = surface.convex_hull
            _, dist, _ = hull.nearest.on_surface(cp.point_b[None])
            assert dist[0] <= 1e-6
        assert np.linalg.norm(cp.point_a - [px, py, 0]) == pytest.approx(0.01, abs=1e-6)


def test_mesh_mesh_normals_are_unit_vectors_from_b_to_a():
    # coal leaves the normal of BVH pairs unset: it must come from the witness points
    _, scene = two_bodies(Mesh(str(HANDLE)), Mesh(str(HANDLE)), modes={"world/a": "bvh"})
    for px, py in [(0.2, 0.0), (-0.15, 0.3), (0.1, 0.9)]:
        scene.update({x: px, y: py})
        cp = scene.closest_points("world/a", "world/b")
        assert cp.distance > 0.01
        np.testing.assert_allclose(cp.normal, (cp.point_a - cp.point_b) / cp.distance, atol=1e-6)


def test_a_finger_hooked_behind_a_handle_bar_has_a_true_gap():
    finger = (-0.03, 0.0)  # between the bar (x ≈ 0) and the drawer front (x ≈ -0.05)
    _, bvh = two_bodies(Sphere(0.003), Mesh(str(HANDLE)), modes={"world/b": "bvh"})
    _, hull = two_bodies(Sphere(0.003), Mesh(str(HANDLE)), modes={"world/b": "hull"})
    for scene in (bvh, hull):
        scene.update({x: finger[0], y: finger[1]})
    assert bvh.closest_points("world/a", "world/b").distance > 0.015
    assert hull.closest_points("world/a", "world/b").distance < 0  # the hull swallows it


def test_a_finger_inside_an_opened_drawer_touches_nothing():
    m = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(m, URDFS["kitchen"], prefix="kitchen", copy_visuals_to_collisions=True)
    drawer = "kitchen/links/sink_area_left_upper_drawer_main"
    q = km.Position("kitchen/joints/sink_area_left_upper_drawer_main_joint")
    pose = km.subs(m.get(f"{drawer}/pose"), {q: 0.4})  # opened 40 cm
    centre = np.asarray(km.as_expr(pose @ km.point3(0, 0, 0.01)).to_numpy()).ravel()[:3]
    m.append("world", Create("fingers", {}))
    m.append(
        "finger",
        Create(
            "fingers/tip",
            RigidBody(pose=km.translation(*centre), collisions=(Shape(Sphere(0.01)),)),
        ),
    )
    scene = CollisionScene(m)
    scene.update({q: 0.4})
    cp = scene.closest_points("fingers/tip", drawer)
    assert cp.distance > 0.02  # a BVH of the furniture mesh: the drawer is hollow
    hull_scene = CollisionScene(m, mesh_modes={"kitchen": "hull"})
    hull_scene.update({q: 0.4})
    assert hull_scene.closest_points("fingers/tip", drawer).distance < 0


def snapshot(scene):
    """Body set, poses and all pairwise distances: what a fresh scene must reproduce."""
    bodies = sorted(scene.bodies, key=str)
    poses = {b: scene.pose(b) for b in bodies}
    dists = {
        (a, b): scene.closest_points(a, b).distance
        for i, a in enumerate(bodies)
        for b in bodies[i + 1 :]
    }
    return bodies, poses, dists


def assert_same(s1, s2):
    b1, p1, d1 = snapshot(s1)
    b2, p2, d2 = snapshot(s2)
    assert b1 == b2
    for b in b1:
        np.testing.assert_allclose(p1[b], p2[b], atol=1e-12)
    for k in d1:
        assert d1[k] == pytest.approx(d2[k], abs=1e-9)


def test_scene_follows_loading_moving_replacing_and_removing():
    m, scene = two_bodies(Sphere(0.2), Box((1, 1, 1)))
    state = {x: 2.0, y: 0.5}
    m.append(
        "c",
        Create(
            "world/c",
            RigidBody(pose=km.translation(0, 3, 0), collisions=(Shape(Cylinder(0.1, 0.5)),)),
        ),
    )
    m.dispatch_events()
    scene.update(state)
    fresh = CollisionScene(m)
    fresh.update(state)
    assert_same(scene, fresh)
    m.replace(
        "b",
        Create(
            "world/b", RigidBody(pose=km.translation(0, 0, 1), collisions=(Shape(Sphere(0.4)),))
        ),
    )
    m.append("gone", Remove("world/c"))
    m.dispatch_events()
    scene.update(state)
    fresh = CollisionScene(m)
    fresh.update(state)
    assert_same(scene, fresh)
    assert set(map(str, scene.bodies)) == {"world/a", "world/b"}


def test_bad_geometry_gives_a_typed_error_naming_body_and_file(tmp_path):
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    broken = tmp_path / "broken.stl"
    broken.write_text("this is not a mesh")
    with pytest.raises(GeometryError, match="y must be a positive number"):
        Box((1, 0, 1))
    m, scene = two_bodies(Sphere(0.2), Box((1, 1, 1)))
    for i, f in enumerate([flat, broken, tmp_path / "missing.stl"]):
        m.append(f"bad{i}", Create(f"world/bad{i}", RigidBody(collisions=(Shape(Mesh(str(f))),))))
    with pytest.warns(RuntimeWarning, match="left out"):
        m.dispatch_events()
    assert set(map(str, scene.bodies)) == {"world/a", "world/b"}  # the rest is intact
    errors = {str(k): v for k, v in scene.errors.items()}
    assert "flat.obj" in errors["world/bad0"] and "degenerate" in errors["world/bad0"]
    assert "broken.stl" in errors["world/bad1"]
    assert "missing.stl" in errors["world/bad2"]
    with pytest.raises(GeometryError, match="world/bad2"):
        CollisionScene(m)


@pytest.fixture(scope="module")
def pr2_in_kitchen():
    m = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(m, URDFS["kitchen"], prefix="kitchen", copy_visuals_to_collisions=True)
        load_urdf(m, URDFS["pr2"], prefix="pr2")
    # stand the PR2 in front of the sink-area drawers (before its links are connected)
    m.insert_after(
        "create pr2/links/base_footprint",
        "place pr2",
        Set("pr2/links/base_footprint/pose", km.translation(0.55, 0.8, 0)),
    )
    return m


def test_pr2_kitchen_pairs_within_0_3_m_equal_a_brute_force_loop(pr2_in_kitchen):
    m = pr2_in_kitchen
    scene = CollisionScene(m)
    fk = ForwardKinematics(m, "pr2", backend="casadi")
    state = dict(
        zip(fk.symbols, np.random.default_rng(2).uniform(-0.3, 0.3, len(fk.symbols)), strict=True)
    )
    scene.update(state)
    found = {
        frozenset((c.body_a, c.body_b))
        for c in scene.pairs_within(0.3)
        if (str(c.body_a).startswith("pr2")) != (str(c.body_b).startswith("pr2"))
    }
    robot = [b for b in scene.bodies if str(b).startswith("pr2/")]
    kitchen = [b for b in scene.bodies if str(b).startswith("kitchen/")]
    brute = {
        frozenset((r, k))
        for r in robot
        for k in kitchen
        if scene.closest_points(r, k).distance < 0.3
    }
    assert found == brute and len(brute) > 5
    between = {
        frozenset((c.body_a, c.body_b)) for c in scene.pairs_within(0.3, between=("pr2", "kitchen"))
    }
    assert between == brute


def test_reused_pair_results_equal_fresh_exact_queries(pr2_in_kitchen):
    """Pairs that did not move, or moved together, reuse their last exact result; after
    every kind of motion the results equal fresh exact queries."""
    scene = CollisionScene(pr2_in_kitchen)
    rng = np.random.default_rng(5)
    symbols = scene.symbols
    robot = np.array([s.dof.startswith("pr2") for s in symbols])
    first = rng.uniform(-0.3, 0.3, len(symbols))
    second = rng.uniform(-0.3, 0.3, len(symbols))
    for state in (first, np.where(robot, second, first), np.where(robot, second, first), second):
        scene.update(state)
        found = scene.pairs_within(0.3)
        assert len(found) > 100
        for c in found:
            fresh = scene.closest_points(c.body_a, c.body_b)
            assert abs(fresh.distance - c.distance) < 1e-9
            np.testing.assert_allclose(c.point_a, fresh.point_a, atol=1e-9)
            np.testing.assert_allclose(c.point_b, fresh.point_b, atol=1e-9)
            np.testing.assert_allclose(c.normal, fresh.normal, atol=1e-9)
            np.testing.assert_allclose(c.local_a, fresh.local_a, atol=1e-9)
    # a body whose symbols did not change keeps its pose object: its pairs are reused
    drawer = "kitchen/links/sink_area_left_upper_drawer_main"
    before = scene.pose(drawer)
    scene.update(np.where(robot, first, second))
    assert scene.pose(drawer) is before
    scene.update(first)
    assert scene.pose(drawer) is not before


def test_a_model_change_keeps_the_scene_configuration():
    m, scene = two_bodies(Sphere(0.2), Box((1, 1, 1)))
    scene.update({x: 2.0, y: 0.0})
    m.append("c", Create("world/c", RigidBody(collisions=(Shape(Sphere(0.1)),))))
    m.dispatch_events()
    np.testing.assert_allclose(scene.pose("world/a")[:3, 3], [2.0, 0.0, 0.0])


def test_small_motions_skip_far_pairs_and_still_equal_fresh_exact_queries(pr2_in_kitchen):
    """Over small steps, a pair last farther than the query distance by more than its
    bodies moved is not queried again; the answers equal fresh exact queries at every
    step, and pair_arrays gives the same as pairs_within."""
    scene = CollisionScene(pr2_in_kitchen)
    rng = np.random.default_rng(7)
    state = rng.uniform(-0.3, 0.3, len(scene.symbols))
    robot = [b for b in scene.bodies if str(b).startswith("pr2/")]
    kitchen = [b for b in scene.bodies if str(b).startswith("kitchen/")]
    for _ in range(6):
        state = state + rng.uniform(-0.01, 0.01, len(state))
        scene.update(state)
        found = {
            frozenset((c.body_a, c.body_b)): c.distance
            for c in scene.pairs_within(0.1, between=("pr2", "kitchen"))
        }
        arrays = scene.pair_arrays(0.1, between=("pr2", "kitchen"))
        paths = arrays.paths
        as_arrays = {
            frozenset((paths[a], paths[b])): d
            for a, b, d in zip(arrays.first, arrays.second, arrays.distance, strict=True)
        }
        brute = {}
        for r in robot:
            for k in kitchen:
                d = scene.closest_points(r, k).distance
                if d < 0.1 and not scene.rules_skip(r, k):
                    brute[frozenset((r, k))] = d
        assert found.keys() == brute.keys() == as_arrays.keys() and len(brute) > 3
        for key, d in brute.items():
            assert found[key] == pytest.approx(d, abs=1e-9)
            assert as_arrays[key] == pytest.approx(d, abs=1e-9)
