"""Convex decomposition as a mesh mode: welded pieces (convex ones exact, closed
non-convex ones through CoACD, open ones as triangles), hollows stay free, cached on disk
by content hash, accuracy measured against the exact BVH, "auto" choosing per mesh, typed
errors for degenerate meshes."""

import numpy as np
import pytest

import kineverse.math as km
from kineverse.errors import GeometryError
from kineverse.geometry import CollisionScene, MeshCache
from kineverse.kinematics import Mesh, RigidBody, Shape, Sphere
from kineverse.model import Create, Model
from robots import DATA

HANDLE = DATA / "iai_kitchen/meshes/handles/Handle60.obj"
x = km.Position("probe/x")


def u_solid(path, size=0.06):
    """A closed U-shaped prism (bar on two posts, one non-convex piece: CoACD's work) as
    an OBJ file."""
    outline = np.array([(0, 0), (3, 0), (3, 2), (2, 2), (2, 1), (1, 1), (1, 2), (0, 2)]) / 3
    cap = [(0, 1, 4), (0, 4, 5), (1, 2, 3), (1, 3, 4), (0, 5, 6), (0, 6, 7)]
    n = len(outline)
    vertices = [(u * size, y, w * size) for y in (0.0, 0.02) for u, w in outline]
    faces = [(a, b, c) for a, b, c in cap] + [(a + n, c + n, b + n) for a, b, c in cap]
    for k in range(n):
        j = (k + 1) % n
        faces += [(k, k + n, j + n), (k, j + n, j)]
    v = np.array(vertices)
    volume = sum(np.dot(v[a], np.cross(v[b], v[c])) for a, b, c in faces)
    if volume < 0:
        faces = [(a, c, b) for a, b, c in faces]
    lines = [f"v {a} {b} {c}" for a, b, c in vertices] + [
        f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def probe_scene(mesh_file, mode):
    m = Model()
    m.append("world", Create("world", {}))
    m.append(
        "probe",
        Create(
            "world/probe",
            RigidBody(pose=km.translation(x, 0, 0), collisions=(Shape(Sphere(0.003)),)),
        ),
    )
    m.append("box", Create("world/box", RigidBody(collisions=(Shape(Mesh(str(mesh_file))),))))
    return m, CollisionScene(m, mesh_modes={"world/box": mode})


def test_a_finger_behind_a_decomposed_handle_bar_keeps_its_true_gap(tmp_cache):
    """The handle is a U (bar on two posts): its hull swallows the gap behind the bar,
    its convex parts keep it like the exact mesh."""
    scenes = {mode: probe_scene(HANDLE, mode)[1] for mode in ("bvh", "decomposition", "hull")}
    for scene in scenes.values():
        scene.update({x: -0.03})  # behind the bar (x ≈ 0), before the drawer front
    d = {mode: s.closest_points("world/probe", "world/box").distance for mode, s in scenes.items()}
    assert d["bvh"] > 0.01 and abs(d["decomposition"] - d["bvh"]) < 2e-3
    assert d["hull"] < 0
    assert len(scenes["decomposition"].objects("world/box")) >= 2


def test_the_decomposition_is_cached_on_disk_by_content(tmp_path, tmp_cache, monkeypatch):
    box = u_solid(tmp_path / "u.obj")
    first = MeshCache().decomposition(Mesh(str(box)))
    files = list((tmp_cache / "coacd").glob("*.npz"))
    assert len(files) == 1
    import kineverse.geometry._decompose as decompose

    def fail(*args, **kwargs):
        raise AssertionError("CoACD ran although the decomposition is cached")

    monkeypatch.setattr(decompose, "_run_coacd", fail)
    copy = tmp_path / "copy.obj"
    copy.write_bytes(box.read_bytes())  # same content, other file: same cache entry
    again = MeshCache().decomposition(Mesh(str(copy)))
    assert len(again.parts) == len(first.parts)
    for a, b in zip(first.parts, again.parts, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(first.errors, again.errors)
    with pytest.raises(AssertionError, match="CoACD ran"):  # other content: computed anew
        MeshCache().decomposition(Mesh(str(copy), scale=(2.0, 2.0, 2.0)))
    assert list((tmp_cache / "coacd").glob("*.npz")) == files


def test_the_measured_error_is_that_of_exact_queries(tmp_path, tmp_cache):
    cache = MeshCache()
    decomposition = cache.decomposition(Mesh(str(HANDLE)))
    stats = decomposition.error_percentiles()
    assert len(decomposition.errors) == 400
    assert stats["p50"] <= stats["p99"] <= stats["max"] < 20
    # the error at a query point is d(parts) − d(mesh): check one point by hand
    _, exact = probe_scene(HANDLE, "bvh")
    _, parts = probe_scene(HANDLE, "decomposition")
    for scene in (exact, parts):
        scene.update({x: -0.05})
    gap = (
        parts.closest_points("world/probe", "world/box").distance
        - exact.closest_points("world/probe", "world/box").distance
    )
    assert abs(gap) <= stats["max"] * 1e-3 + 1e-9


def test_auto_uses_the_decomposition_only_where_it_is_accurate(tmp_path, tmp_cache):
    box = Mesh(str(HANDLE))
    assert MeshCache().chosen_mode(box, "auto") == "decomposition"
    strict = MeshCache(tolerance=1e-9)  # nothing is that accurate
    if strict.decomposition(box).error_percentiles()["p99"] > 1e-6:
        assert strict.chosen_mode(box, "auto") == "bvh"
    assert MeshCache().chosen_mode(box, "hull") == "hull"


def test_a_degenerate_mesh_is_a_typed_error_and_the_scene_stays(tmp_path, tmp_cache):
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    box = HANDLE
    m, scene = probe_scene(box, "decomposition")
    m.append("flat", Create("world/flat", RigidBody(collisions=(Shape(Mesh(str(flat))),))))
    with pytest.warns(RuntimeWarning, match="left out"):
        m.dispatch_events()
    assert "flat.obj" in {str(k): v for k, v in scene.errors.items()}["world/flat"]
    assert set(map(str, scene.bodies)) == {"world/probe", "world/box"}
    scene.update({x: -0.03})
    assert scene.closest_points("world/probe", "world/box").distance > 0.01
    with pytest.raises(GeometryError, match="unknown mesh mode"):
        MeshCache().geometries(Mesh(str(box)), "voxels")  # type: ignore[arg-type]


def test_branch_and_bound_over_parts_equals_the_minimum_over_every_part(tmp_cache):
    """A body of many convex parts: pairs_within's branch and bound (parts in the order
    of their bounding volumes' distance, skipped when they cannot beat the best) gives
    the minimum over every part pair, with the witness points of that part; and it
    queries fewer parts than there are."""
    import coal

    _, scene = probe_scene(HANDLE, "decomposition")
    parts = scene.objects("world/box")
    probe = scene.objects("world/probe")[0]
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.enable_signed_distance = True
    rng = np.random.default_rng(3)
    calls = 0
    for offset in rng.uniform(-0.08, 0.08, 25):
        scene.update({x: offset})
        found = scene.pairs_within(0.2)
        calls += scene._queries.calls
        brute = []
        for part in parts:
            result.clear()
            brute.append(coal.distance(probe, part, request, result))
        assert len(found) == 1
        assert found[0].distance == pytest.approx(min(brute), abs=1e-9)
        fresh = scene.closest_points("world/probe", "world/box")
        assert fresh.distance == pytest.approx(min(brute), abs=1e-9)
        np.testing.assert_allclose(found[0].point_b, fresh.point_b, atol=1e-9)
    assert calls < 25 * len(parts)


def test_a_rebuilt_body_does_not_reuse_the_old_geometrys_results():
    from kineverse.model import Set

    m = Model()
    m.append("world", Create("world", {}))
    m.append(
        "a",
        Create(
            "world/a", RigidBody(pose=km.translation(1, 0, 0), collisions=(Shape(Sphere(0.1)),))
        ),
    )
    m.append("b", Create("world/b", RigidBody(collisions=(Shape(Sphere(0.1)),))))
    scene = CollisionScene(m)
    assert scene.pairs_within(2.0)[0].distance == pytest.approx(0.8)
    m.append("bigger", Set("world/b/collisions", (Shape(Sphere(0.3)),)))
    m.dispatch_events()
    assert scene.pairs_within(2.0)[0].distance == pytest.approx(0.6)


def test_a_decomposition_taking_too_long_is_stopped_cached_and_auto_falls_back(tmp_path, tmp_cache):
    import time

    handle = Mesh(str(u_solid(tmp_path / "u.obj")))
    with pytest.raises(GeometryError, match=r"took longer than 0\.05 s"):
        MeshCache(timeout=0.05).decomposition(handle)
    start = time.perf_counter()
    with pytest.raises(GeometryError, match="cached"):  # the failure is remembered
        MeshCache(timeout=0.05).decomposition(handle)
    assert time.perf_counter() - start < 0.5
    assert MeshCache(timeout=0.05).chosen_mode(handle, "auto") == "bvh"
    assert len(MeshCache(timeout=None).decomposition(handle).parts) >= 2  # more time: done
    assert MeshCache(timeout=0.05).chosen_mode(handle, "auto") == "decomposition"


def test_welded_pieces_convex_exact_non_convex_through_coacd_open_as_triangles(tmp_path, tmp_cache):
    """A triangle soup of a box (every face its own vertices) welds into one exact part;
    a closed U goes to CoACD; an open surface stays triangles; both in one mesh."""
    box = [(x_, y_, z_) for x_ in (0, 0.1) for y_ in (0, 0.1) for z_ in (0, 0.1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    soup, lines = 0, []
    for a, b, c, d in quads:
        for tri in ((a, b, c), (a, c, d)):
            lines += [f"v {' '.join(map(str, box[i]))}" for i in tri]
            lines.append(f"f {soup + 1} {soup + 2} {soup + 3}")
            soup += 3
    path = tmp_path / "soup.obj"
    path.write_text("\n".join(lines) + "\n")
    found = MeshCache().decomposition(Mesh(str(path)))
    assert len(found.parts) == 1 and len(found.surface[1]) == 0
    assert found.error_percentiles()["max"] < 1e-3  # mm: exact up to coal's tolerance
    u = u_solid(tmp_path / "u.obj").read_text()
    lid = "v 0.5 0 0\nv 0.6 0 0\nv 0.5 0.1 0\nf 17 18 19\n"  # an open triangle
    both = tmp_path / "both.obj"
    both.write_text(u + lid)
    found = MeshCache().decomposition(Mesh(str(both)))
    assert len(found.parts) >= 2 and len(found.surface[1]) == 1
    assert found.error_percentiles()["p99"] < 2.0
    _, scene = probe_scene(both, "decomposition")
    assert len(scene.objects("world/box")) == len(found.parts) + 1  # parts and the BVH


def test_the_iai_kitchen_oven_body_decomposes_exactly_in_seconds(tmp_cache):
    """The oven body (CoACD ran out of time on its unwelded triangles) is seven boxes."""
    oven = Mesh(str(DATA / "iai_kitchen/meshes/oven/OvenMain.obj"))
    found = MeshCache(timeout=30).decomposition(oven)
    assert len(found.parts) == 7
    assert found.error_percentiles()["p99"] < 0.01
