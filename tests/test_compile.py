import os

import numpy as np
import pytest

import kineverse.math as km
from kineverse.errors import CompileError

QS = [km.Position(f"chain/q{i}") for i in range(6)]


def chain_poses(qs):
    t, poses = np.eye(4), []
    for i, q in enumerate(qs):
        t = (
            t
            @ km.translation(0.1, 0.0, 0.05 * i)
            @ (km.rotation_z(q) if i % 2 else km.rotation_y(q))
        )
        poses.append(t)
    return poses


def numeric_poses(values):
    return np.array(chain_poses(values))  # the spatial functions take numbers too


@pytest.mark.parametrize("backend", ["casadi", "c"])
def test_stacked_poses_single_and_batched(backend):
    f = km.compile(chain_poses(QS), QS, backend=backend)
    assert f.backend == backend
    x = np.linspace(-1, 1, len(QS))
    np.testing.assert_allclose(f(x), numeric_poses(x), atol=1e-12)
    xs = np.random.default_rng(0).uniform(-3, 3, (203, len(QS)))  # not a multiple of a chunk
    batch = f.batch(xs)
    assert batch.shape == (203, len(QS), 4, 4)
    for i in (0, 63, 64, 202):
        np.testing.assert_allclose(batch[i], numeric_poses(xs[i]), atol=1e-12)
    assert f.batch(np.zeros((0, len(QS)))).shape == (0, len(QS), 4, 4)


def test_results_are_fresh_arrays_not_views_of_scratch_memory():
    f = km.compile(QS[0] * 2, QS[:1])
    first = f(np.array([1.0]))
    second = f(np.array([2.0]))
    assert float(first) == 2.0 and float(second) == 4.0


def test_dict_outputs_keep_shapes_and_accept_mappings():
    q0, q1 = QS[:2]
    t = km.translation(q0, 0, 0) @ km.rotation_z(q1)
    f = km.compile(
        {"pose": t, "p": km.position_of(t), "s": q0 * q1, "nested": {"both": [q0, q1]}}, [q0, q1]
    )
    out = f({q0: 2.0, q1: 0.0})
    assert out["pose"].shape == (4, 4)
    assert out["p"].shape == (4,)
    assert out["s"].shape == ()
    np.testing.assert_allclose(out["nested"]["both"], [2.0, 0.0])
    batch = f.batch([[1.0, 0.0], [3.0, 0.0]])
    np.testing.assert_allclose(batch["p"][:, 0], [1.0, 3.0])
    assert batch["pose"].shape == (2, 4, 4)


def test_extra_arguments_are_fine_and_order_is_explicit():
    a, b, c = QS[:3]
    f = km.compile(a - b, [b, c, a])
    assert f.args == (b, c, a)
    assert float(f(np.array([1.0, 100.0, 3.0]))) == 2.0


def test_missing_symbols_are_named():
    a, b, c = QS[:3]
    with pytest.raises(CompileError, match="chain/q2__position") as info:
        km.compile(a + c, [a, b])
    assert info.value.missing == ("chain/q2__position",)


def test_bad_argument_lists_and_calls_are_rejected():
    a, b = QS[:2]
    with pytest.raises(CompileError, match="more than once"):
        km.compile(a, [a, a])
    with pytest.raises(CompileError, match="typed symbols"):
        km.compile(a, ["a"])
    with pytest.raises(CompileError, match="share"):
        km.compile([a, km.vector([a, b])], [a, b])
    with pytest.raises(CompileError, match="backend"):
        km.compile(a, [a], backend="gpu")
    f = km.compile(a + b, [a, b])
    with pytest.raises(CompileError, match="expected 2"):
        f(np.zeros(3))
    with pytest.raises(CompileError, match="no value given"):
        f({a: 1.0})
    with pytest.raises(CompileError, match="shape"):
        f.batch(np.zeros((4, 3)))


def test_custom_gradient_expressions_compile_to_their_value():
    th = QS[0]
    bx = km.augment(QS[1], {km.Velocity("w"): km.cos(th)})
    f = km.compile([bx * 2, km.gradient(bx)[km.Velocity("w")]], [th, QS[1]])
    np.testing.assert_allclose(f(np.array([0.0, 1.5])), [3.0, 1.0])


def test_c_code_is_cached_by_content_hash(tmp_cache):
    a, b = QS[:2]
    f1 = km.compile(km.sin(a) * b, [a, b], backend="c")
    assert f1.library is not None and f1.library.parent == tmp_cache / "codegen"
    stamp = os.stat(f1.library).st_mtime_ns
    f2 = km.compile(km.sin(a) * b, [a, b], backend="c")
    assert f2.library == f1.library and os.stat(f2.library).st_mtime_ns == stamp
    f3 = km.compile(km.cos(a) * b, [a, b], backend="c")
    assert f3.library != f1.library
    assert float(f2(np.array([np.pi / 2, 3.0]))) == pytest.approx(3.0)


def test_without_a_compiler_the_interpreted_form_is_used(tmp_cache, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/compiler")
    a = QS[0]
    with pytest.warns(RuntimeWarning, match="interpreted"):
        f = km.compile(a * 3, [a], backend="c")
    assert f.backend == "casadi" and f.library is None
    assert float(f(np.array([2.0]))) == 6.0
