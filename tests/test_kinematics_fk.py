"""Forward kinematics against Pinocchio, the reference, on real robots and the kitchen."""

import warnings

import numpy as np
import pinocchio as pin
import pytest

import kineverse.math as km
from kineverse.kinematics import ForwardKinematics, load_urdf
from kineverse.model import Model, escape_part
from robots import URDFS


def load(name, **kwargs):
    m = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # Fetch lacks one visual mesh
        path = load_urdf(m, URDFS[name], prefix=name, **kwargs)
    return m, path


def random_configuration(obj, fk, rng):
    values = {}
    for s in fk.symbols:
        lim = obj.joints[s.path[-1]].limits
        lo = -np.pi if lim.lower is None else lim.lower
        hi = np.pi if lim.upper is None else lim.upper
        values[s] = rng.uniform(lo, hi)
    return values


def pinocchio_configuration(pm, obj, values):
    """Pinocchio's q for our joint values; mimic joints are set consistently."""
    q = pin.neutral(pm)
    for jid in range(1, pm.njoints):
        jm = pm.joints[jid]
        joint = obj.joints[escape_part(pm.names[jid])]
        pos = float(km.subs(km.as_expr(joint.position), values))
        if jm.nq == 1:
            q[jm.idx_q] = pos
        elif jm.nq == 2:  # continuous joints are (cos, sin)
            q[jm.idx_q : jm.idx_q + 2] = np.cos(pos), np.sin(pos)
        else:
            raise AssertionError(f"unexpected joint {pm.names[jid]} with nq={jm.nq}")
    return q


@pytest.mark.parametrize("name", ["pr2", "tiago", "panda", "ur5", "fetch", "kitchen", "testbot"])
def test_every_link_pose_equals_pinocchio(name):
    m, path = load(name)
    obj = m.get(path)
    fk = ForwardKinematics(m, path, backend="casadi")
    pm = pin.buildModelFromUrdf(str(URDFS[name]))
    pd = pm.createData()
    rng = np.random.default_rng(7)
    bodies = [(f.name, i) for i, f in enumerate(pm.frames) if f.type == pin.FrameType.BODY]
    assert len(bodies) == len(fk.links)
    for _ in range(5):
        values = random_configuration(obj, fk, rng)
        poses = fk.poses(np.array([values[s] for s in fk.symbols]))
        pin.framesForwardKinematics(pm, pd, pinocchio_configuration(pm, obj, values))
        for link, fid in bodies:
            np.testing.assert_allclose(
                poses[escape_part(link)],
                pd.oMf[fid].homogeneous,
                atol=1e-9,
                err_msg=f"{name}: {link}",
            )


def test_kitchen_has_its_23_movable_joints_and_limits():
    m, path = load("kitchen")
    fk = ForwardKinematics(m, path, backend="casadi")
    assert len(fk.symbols) == 23
    drawers = [s for s in fk.symbols if m.bounds(s)[1] == pytest.approx(0.48)]
    assert len(drawers) == 15


def test_c_backend_batches_match_single_calls():
    m, path = load("panda")
    fk = ForwardKinematics(m, path, backend="c")
    qs = np.random.default_rng(0).uniform(-1, 1, (100, len(fk.symbols)))
    batch = fk.batch(qs)
    assert batch.shape == (100, len(fk.links), 4, 4)
    np.testing.assert_allclose(batch[42], fk(qs[42]), atol=1e-14)


def test_configuration_vectors_by_joint_name():
    m, path = load("panda")
    fk = ForwardKinematics(m, path, backend="casadi")
    q = fk.vector({"panda_joint2": 0.5, km.Position("panda/joints/panda_joint4"): -1.0})
    assert q[fk.symbols.index(km.Position("panda/joints/panda_joint2"))] == 0.5
    assert q[fk.symbols.index(km.Position("panda/joints/panda_joint4"))] == -1.0
    with pytest.raises(Exception, match="not a DoF"):
        fk.vector({"no_such_joint": 1.0})
    with pytest.raises(Exception, match="it mimics panda_finger_joint1: set that one"):
        fk.vector({"panda_finger_joint2": 0.01})  # Pinocchio's models take it as a DoF
    with pytest.raises(Exception, match="a joint without a DoF of its own"):
        fk.vector({"panda_hand_joint": 0.0})
