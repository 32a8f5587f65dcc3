import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kineverse.math as km
from helpers import evaluate, gradient_values
from kineverse.demos.diffdrive import diff_drive_base
from kineverse.errors import ShapeError, SymbolError

a, b, c, x, y = (km.Position(n) for n in "abcxy")


def same(e1, e2, values):
    np.testing.assert_allclose(evaluate(e1, values), evaluate(e2, values), atol=1e-12)


def test_gradient_of_sin_a_times_b():
    g = km.gradient(km.sin(a) * b)
    assert set(g) == {km.Velocity("a"), km.Velocity("b")}
    vals = {a: 0.3, b: -1.7}
    same(g[km.Velocity("a")], km.cos(a) * b, vals)
    same(g[km.Velocity("b")], km.sin(a), vals)


def test_tangent_shifts_every_symbol_up_one_order():
    vb = km.Velocity("b")
    t = km.tangent(a - 2 * vb + c**2)
    assert km.free_symbols(t) == {km.Velocity("a"), km.Acceleration("b"), c, km.Velocity("c")}
    vals = {km.Velocity("a"): 0.4, km.Acceleration("b"): -0.3, c: 1.5, km.Velocity("c"): 2.0}
    same(t, km.Velocity("a") - 2 * km.Acceleration("b") + 2 * c * km.Velocity("c"), vals)


def test_x_times_x_squared_is_3x2_whatever_was_computed_before():
    sq = x**2
    km.gradient(sq)  # computing (and caching) an operand's gradient first must not matter
    km.gradient(x)
    g = km.gradient(x * sq)
    same(g[km.Velocity("x")], 3 * x**2, {x: 1.3})
    assert float(evaluate(km.gradient(sq * x)[km.Velocity("x")], {x: 2.0})[0, 0]) == 12.0


def test_gradient_of_x_minus_5_and_x_over_3():
    assert gradient_values(x - 5, {x: 7.0}) == {"x__velocity": np.ones((1, 1))}
    g = gradient_values(x / 3, {x: 7.0})
    assert list(g) == ["x__velocity"]
    assert g["x__velocity"][0, 0] == pytest.approx(1 / 3)
    assert km.gradient(5 - x)[km.Velocity("x")].is_identical(km.as_expr(-1))


R, L = 0.05, 0.4


@pytest.fixture
def base():
    return diff_drive_base("dd", radius=R, separation=L)


def test_differential_drive_base_gradients_carry_wheel_entries(base):
    x_, y_, th = base.dofs()
    wl, wr = base.wheels[0], base.wheels[1]
    vals = {th: 0.7}
    gx, gy, gth = (km.gradient(e) for e in base.coordinates())
    assert set(gx) == {x_.derivative(), wl, wr}
    assert set(gy) == {y_.derivative(), wl, wr}
    assert set(gth) == {th.derivative(), wl, wr}
    same(gx[x_.derivative()], 1, vals)
    for w in (wl, wr):
        same(gx[w], R / 2 * np.cos(0.7), vals)
        same(gy[w], R / 2 * np.sin(0.7), vals)
    same(gth[wl], -R / L, vals)
    same(gth[wr], R / L, vals)  # left and right not swapped: +ω_r turns left


def test_a_point_on_the_base_moves_with_the_wheels_in_x_and_y_only(base):
    x_, y_, th = base.dofs()
    p_world = base.motion() @ km.point3(0.2, 0.1, 0.3)
    vals = {x_: 0.1, y_: -0.2, th: 0.4}
    for i in (0, 1):
        g = km.gradient(p_world[i])
        for w in (base.wheels[0], base.wheels[1]):
            assert abs(evaluate(g[w], vals)[0, 0]) > 1e-3
    gz = km.gradient(p_world[2])
    assert base.wheels[0] not in gz and base.wheels[1] not in gz


def test_wheel_entries_follow_the_chain_rule_through_the_offset(base):
    x_, y_, th = base.dofs()
    ox, oy = 0.2, 0.1
    px = (base.motion() @ km.point3(ox, oy, 0))[0]
    t = 0.4
    # p_x = x + ox cos θ − oy sin θ: ∂/∂ω_l = r/2 cos θ + (−ox sin θ − oy cos θ)(−r/L)
    expected = R / 2 * np.cos(t) + (-ox * np.sin(t) - oy * np.cos(t)) * (-R / L)
    got = evaluate(km.gradient(px)[base.wheels[0]], {x_: 0, y_: 0, th: t})[0, 0]
    assert got == pytest.approx(expected, abs=1e-12)


def test_gt_has_the_difference_gradient_and_is_a_step():
    g = km.gradient(km.gt(x, y))
    assert set(g) == {km.Velocity("x"), km.Velocity("y")}
    same(g[km.Velocity("x")], 1, {x: 0, y: 0})
    same(g[km.Velocity("y")], -1, {x: 0, y: 0})
    assert evaluate(km.gt(x, y), {x: 1.0, y: 0.99})[0, 0] == pytest.approx(1)
    assert evaluate(km.gt(x, y), {x: 0.99, y: 1.0})[0, 0] == pytest.approx(0)
    assert evaluate(km.lt(x, y), {x: 0.99, y: 1.0})[0, 0] == pytest.approx(1)


def test_and_or_not_follow_the_logic_rules():
    both = km.logic_and(km.gt(x, 0.5), km.gt(y, 0.1))
    g = gradient_values(both, {x: 0.0, y: 0.0})
    assert g == {"x__velocity": np.ones((1, 1)), "y__velocity": np.ones((1, 1))}
    g_not = gradient_values(km.logic_not(km.gt(x, 0.5)), {x: 0.0})
    assert g_not == {"x__velocity": -np.ones((1, 1))}
    either = km.logic_or(km.gt(x, 0.5), km.gt(y, 0.1))
    assert gradient_values(either, {x: 0.0, y: 0.0}) == g
    for xv, yv, expect_and, expect_or in [(1, 1, 1, 1), (1, 0, 0, 1), (0, 1, 0, 1), (0, 0, 0, 0)]:
        vals = {x: xv, y: yv}
        assert evaluate(both, vals)[0, 0] == pytest.approx(expect_and)
        assert evaluate(either, vals)[0, 0] == pytest.approx(expect_or)


def test_logic_on_numbers_stays_numeric():
    assert km.gt(1.0, 0.0) == pytest.approx(1.0)
    assert km.logic_and(1.0, 0.0) == 0.0
    assert km.logic_or(1.0, 0.0) == 1.0


def test_overridden_entries_replace_only_their_key():
    e = km.augment(x * y, {km.Velocity("x"): 7.0})
    g = gradient_values(e, {x: 2.0, y: 3.0})
    assert g == {"x__velocity": np.full((1, 1), 7.0), "y__velocity": np.full((1, 1), 2.0)}


def test_custom_entries_propagate_through_every_function():
    w = km.Velocity("w")
    u = km.augment(x, {w: 2.0})  # ∇u = {ẋ: 1, w: 2}
    funcs = [
        km.sin,
        km.cos,
        km.tan,
        km.exp,
        km.sinh,
        km.cosh,
        km.tanh,
        km.atan,
        km.asinh,
        lambda v: km.asin(v / 4),
        lambda v: km.acos(v / 4),
        lambda v: km.atanh(v / 4),
        lambda v: km.acosh(v + 2),
        lambda v: km.log(v + 2),
        lambda v: km.sqrt(v + 2),
        abs,
        lambda v: v**3,
        lambda v: 2**v,
        lambda v: km.atan2(v, 2.0),
        lambda v: km.atan2(1.5, v),
        lambda v: km.maximum(v, -1.0),
        lambda v: km.minimum(v, 3.0),
        lambda v: 1 / v,
        lambda v: km.power(v, v),
    ]
    for f in funcs:
        e = f(u)
        g = km.gradient(e)
        vx = evaluate(g[km.Velocity("x")], {x: 0.7})[0, 0]
        vw = evaluate(g[w], {x: 0.7})[0, 0]
        assert vw == pytest.approx(2 * vx, rel=1e-12, abs=1e-12), f


def test_custom_entries_propagate_through_matrix_products():
    w = km.Velocity("w")
    u = km.augment(x, {w: 3.0})
    m = km.rotation_z(u) @ km.translation(u, 1.0, 0) @ np.diag([1.0, 2.0, 3.0, 1.0])
    g = km.gradient(m)
    np.testing.assert_allclose(
        evaluate(g[w], {x: 0.3}), 3 * evaluate(g[km.Velocity("x")], {x: 0.3}), atol=1e-12
    )


@pytest.mark.parametrize(
    "combine",
    [
        lambda e: 2.0 * e,
        lambda e: e * 2.0,
        lambda e: np.float64(2.0) * e,
        lambda e: e * np.float64(2.0),
        lambda e: ca.SX(2.0) * e,
        lambda e: e * ca.DM(2.0),
        lambda e: ca.SX(1.0) + e + ca.SX(1.0),
        lambda e: np.array([[1.0]]) + e,
        lambda e: 2 - e,
        lambda e: 2 / e,
        lambda e: e / np.float64(0.5),
    ],
)
def test_plain_operands_mix_with_augmented_ones_in_any_order(combine):
    w = km.Velocity("w")
    u = km.augment(x, {w: 2.0})
    e = combine(u)
    assert isinstance(e, km.Expr)
    g = km.gradient(e)
    vx = evaluate(g[km.Velocity("x")], {x: 0.9})
    np.testing.assert_allclose(evaluate(g[w], {x: 0.9}), 2 * vx, atol=1e-12)
    plain = combine(x)
    np.testing.assert_allclose(evaluate(plain, {x: 0.9}), evaluate(e, {x: 0.9}))


def test_numpy_vector_on_the_left_of_an_expression():
    v = km.vector([x, y])
    e = np.array([1.0, 2.0]).reshape(2, 1) * v
    assert e.shape == (2, 1)
    np.testing.assert_allclose(evaluate(e, {x: 3.0, y: 4.0}).ravel(), [3.0, 8.0])


def test_jacobian_uses_augmented_entries_and_zero_columns(base):
    p = (base.motion() @ km.point3(0.1, 0, 0))[:2]
    wrt = [base.wheels[0], base.wheels[1], base.dofs()[0].derivative(), km.Velocity("other")]
    j = km.jacobian(p, wrt)
    assert j.shape == (2, 4)
    vals = {s: 0.0 for s in base.dofs()}
    expected = np.array([[R / 2, R / 2, 1, 0], [-0.1 * R / L, 0.1 * R / L, 0, 0]])
    np.testing.assert_allclose(evaluate(j, vals), expected, atol=1e-12)
    plain = km.jacobian(km.vector([x * y, km.sin(x)]), [km.Velocity("x"), km.Velocity("y")])
    np.testing.assert_allclose(evaluate(plain, {x: 0.0, y: 2.0}), [[2, 0], [1, 0]], atol=1e-12)


def test_substitution_grounds_and_partially_assigns():
    e = km.sin(a) * b + c
    partial = km.subs(e, {a: 0.5, c: b})
    assert km.free_symbols(partial) == {b}
    same(partial, np.sin(0.5) * b + b, {b: 1.2})
    assert float(e.subs({a: 0.0, b: 1.0, c: 2.0})) == pytest.approx(2.0)


def test_substitution_reaches_into_custom_entries(base):
    x_, _, th = base.dofs()
    moved = km.subs(base.coordinates()[0], {th: 0.0})
    g = km.gradient(moved)
    assert evaluate(g[base.wheels[0]], {x_: 0.0})[0, 0] == pytest.approx(R / 2)
    # the original is untouched
    assert km.free_symbols(km.gradient(base.coordinates()[0])[base.wheels[0]]) == {th}


def test_foreign_casadi_symbols_are_reported_by_name():
    foreign = km.as_expr(ca.SX.sym("stranger")) + x
    with pytest.raises(SymbolError, match="stranger"):
        km.gradient(foreign)


def test_shape_errors_are_typed():
    with pytest.raises(ShapeError):
        km.vector([x, y]) + km.vector([x, y, a])
    with pytest.raises(ShapeError):
        km.augment(x, {km.Velocity("w"): km.vector([1, 2])})
    with pytest.raises(SymbolError):
        km.augment(x, {"w": 1.0})


# --- property test: no custom entries → gradient == CasADi Jacobian == finite differences ------
SYMS = [km.Position(f"p{i}") for i in range(3)]
UNARY = [
    km.sin,
    km.cos,
    km.tanh,
    km.atan,
    km.asinh,
    lambda e: km.exp(km.sin(e)),
    lambda e: km.log(1 + e * e),
    lambda e: km.sqrt(1 + e * e),
    lambda e: e * e,
    lambda e: km.asin(km.tanh(e) * 0.9),
    lambda e: km.acos(km.tanh(e) * 0.9),
    lambda e: -e,
    lambda e: km.cosh(km.sin(e)),
    lambda e: km.sinh(km.sin(e)),
]
BINARY = [
    lambda p, q: p + q,
    lambda p, q: p - q,
    lambda p, q: p * q,
    lambda p, q: p / (1.5 + km.sin(q)),
    lambda p, q: km.atan2(p, 2 + km.cos(q)),
    lambda p, q: km.power(1.5 + km.sin(p), q),
]

leaves = st.one_of(st.sampled_from(SYMS), st.floats(-2, 2).map(km.as_expr))
trees = st.recursive(
    leaves,
    lambda kids: st.one_of(
        st.tuples(st.sampled_from(UNARY), kids).map(lambda t: t[0](t[1])),
        st.tuples(st.sampled_from(BINARY), kids, kids).map(lambda t: t[0](t[1], t[2])),
    ),
    max_leaves=8,
)


@settings(max_examples=60, deadline=None)
@given(trees, st.lists(st.floats(-1.5, 1.5), min_size=3, max_size=3))
def test_gradient_equals_casadi_jacobian_and_finite_differences(e, point):
    values = dict(zip(SYMS, point, strict=True))
    g = km.gradient(e)
    f = km.compile(e, SYMS)
    jac = ca.Function(
        "j",
        [ca.vertcat(*[s.sx for s in SYMS])],
        [ca.jacobian(e.value_sx, ca.vertcat(*[s.sx for s in SYMS]))],
    )
    reference = np.array(jac(point)).ravel()
    h = 1e-6
    for i, s in enumerate(SYMS):
        got = evaluate(g[s.derivative()], values)[0, 0] if s.derivative() in g else 0.0
        assert got == pytest.approx(reference[i], rel=1e-9, abs=1e-9)
        up, down = np.array(point), np.array(point)
        up[i] += h
        down[i] -= h
        fd = (float(f(up)) - float(f(down))) / (2 * h)
        assert got == pytest.approx(fd, rel=1e-4, abs=1e-5)
