"""Expressions and gradients print readably: DoF names with dots for their order."""

import kineverse.math as km


def test_gradients_print_like_the_math():
    a, b = km.Position("a"), km.Position("b")
    assert repr(km.gradient(km.sin(a) * b)) == "{ȧ: b·cos(a), ḃ: sin(a)}"
    assert isinstance(km.gradient(a), dict)


def test_orders_are_dots_over_the_name():
    a = km.Position("a")
    marks = [km.pretty(s) for s in (a, a.derivative(), a.derivative().derivative())]
    assert marks == ["a", "\u0227", "\u00e4"]  # precomposed ȧ, ä
    assert km.pretty(km.tangent(a - 2 * km.Velocity("b"))) == "ȧ − 2·b̈"
    assert km.pretty(km.Position("fetch/joints/x") * 3) == "3·fetch/joints/x"
    assert km.pretty(2.5) == "2.5"
