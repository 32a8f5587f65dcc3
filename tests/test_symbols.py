import pickle

import pytest

import kineverse.math as km
from kineverse.errors import KineverseError, SymbolError

ORDERS = [km.Position, km.Velocity, km.Acceleration, km.Jerk, km.Snap]


def test_same_name_and_order_is_the_same_symbol():
    assert km.Position("a") is km.Position("a")
    assert km.Velocity("a") is km.Symbol.of("a", 1)
    assert km.Position("a") is not km.Velocity("a")
    assert hash(km.Position("a")) == hash(km.Position("a"))


@pytest.mark.parametrize("order", range(5))
def test_each_order_knows_its_dof_and_order(order):
    s = ORDERS[order]("robot/joints/elbow")
    assert s.dof == "robot/joints/elbow"
    assert s.order == order
    assert isinstance(s, ORDERS[order])
    assert s.name == f"robot/joints/elbow__{km.ORDER_NAMES[order]}"


def test_derivative_and_integral_walk_the_orders():
    p = km.Position("q")
    assert p.derivative() is km.Velocity("q")
    assert p.derivative().derivative().derivative().derivative() is km.Snap("q")
    assert km.Snap("q").integral().integral() is km.Acceleration("q")
    assert km.Jerk("q").integral().integral().integral() is p


def test_no_derivative_past_snap_and_no_integral_below_position():
    with pytest.raises(SymbolError, match="beyond snap"):
        km.Snap("q").derivative()
    with pytest.raises(SymbolError, match="below position"):
        km.Position("q").integral()


def test_model_paths_map_to_dof_names_and_back():
    s = km.Position(("pr2", "joints", "torso_lift"))
    assert s is km.Position("pr2/joints/torso_lift")
    assert s.path == ("pr2", "joints", "torso_lift")
    assert km.dof_name(s.path) == s.dof
    assert km.symbol_from_name(km.Velocity(s.path).name) is km.Velocity(s.dof)


@pytest.mark.parametrize("bad", ["", "a//b", "/a", "a b", ("a", ""), ("a/b", "c")])
def test_invalid_dof_paths_are_rejected(bad):
    with pytest.raises(SymbolError):
        km.Position(bad)


@pytest.mark.parametrize("bad", ["a", "a__speed", "__position_x", "a_position"])
def test_unparseable_symbol_names_are_rejected(bad):
    with pytest.raises(SymbolError, match="not a typed symbol name"):
        km.symbol_from_name(bad)


def test_symbol_of_rejects_bad_orders_and_base_class_construction():
    with pytest.raises(SymbolError, match="order must be"):
        km.Symbol.of("a", 5)
    with pytest.raises(SymbolError):
        km.Symbol("a")


def test_symbols_survive_pickling_as_the_same_object():
    s = km.Jerk("arm/joints/wrist")
    assert pickle.loads(pickle.dumps(s)) is s


def test_errors_share_one_root():
    assert issubclass(SymbolError, KineverseError)
