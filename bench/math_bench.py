"""Math-layer benchmark: a 30-joint serial chain through Kineverse and through plain CasADi.

Cases: (a) the poses of all 30 links, (b) the Jacobian of the tip position w.r.t. the 30
joint velocities. For each: expression build time, compile time (Kineverse interpreted
and C; plain ``casadi.Function``), per-call time of one configuration and of a batch of
10k configurations. Plain CasADi is called the way its users call it (``f(x)`` with numpy,
``f.map(N)`` for batches). A third case measures what custom gradient entries cost: the
same chain on a differential-drive base.

Run: ``python bench/math_bench.py [--joints 30] [--batch 10000]``; prints JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import sys
import tempfile
import time

import casadi as ca
import numpy as np

import kineverse.math as km

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _timing import per_call_us

AXES = ("z", "y", "x")


def _offset(i: int) -> np.ndarray:
    return km.translation(0.1, 0.01 * (i % 3), 0.05) @ km.rpy(0.1, 0.2 * (i % 2), 0.3)


def build_kineverse(n: int, base: km.Expr | None = None) -> tuple[list, list, km.Expr]:
    qs = [km.Position(f"bench/q{i}") for i in range(n)]
    rot = {"x": km.rotation_x, "y": km.rotation_y, "z": km.rotation_z}
    t = np.eye(4) if base is None else base
    poses = []
    for i, q in enumerate(qs):
        t = t @ _offset(i) @ rot[AXES[i % 3]](q)
        poses.append(t)
    tip = km.position_of(poses[-1])[:3]
    jac = km.jacobian(tip, [q.derivative() for q in qs])
    return qs, poses, jac


def _ca_rot(axis: str, q: ca.SX) -> ca.SX:
    c, s = ca.cos(q), ca.sin(q)
    m = {
        "x": [[1, 0, 0], [0, c, -s], [0, s, c]],
        "y": [[c, 0, s], [0, 1, 0], [-s, 0, c]],
        "z": [[c, -s, 0], [s, c, 0], [0, 0, 1]],
    }[axis]
    rows = [ca.horzcat(*r, 0) for r in m]
    return ca.vertcat(*rows, ca.horzcat(0, 0, 0, 1))


def build_casadi(n: int) -> tuple[ca.SX, list, ca.SX]:
    q = ca.SX.sym("q", n)
    t = ca.SX.eye(4)
    poses = []
    for i in range(n):
        t = t @ ca.DM(_offset(i)) @ _ca_rot(AXES[i % 3], q[i])
        poses.append(t)
    tip = poses[-1][:3, 3]
    return q, poses, ca.jacobian(tip, q)


def timed(fn, repeat: int = 5) -> tuple[float, object]:
    """Median wall time of ``fn()`` over ``repeat`` runs, and its last result."""
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def bench_case(name: str, kv_outputs, ca_outputs, qs, q_sx, batch: int, check) -> dict:
    n = len(qs)
    rng = np.random.default_rng(0)
    x = rng.uniform(-np.pi, np.pi, n)
    xs = rng.uniform(-np.pi, np.pi, (batch, n))
    result: dict = {}

    t_int, f_int = timed(lambda: km.compile(kv_outputs, qs), repeat=3)
    os.environ["KINEVERSE_CACHE_DIR"] = tempfile.mkdtemp(prefix="kv-bench-")
    start = time.perf_counter()
    f_c = km.compile(kv_outputs, qs, backend="c")
    t_c_cold = time.perf_counter() - start
    t_c_warm, _ = timed(lambda: km.compile(kv_outputs, qs, backend="c"), repeat=3)
    out_flat = ca.vertcat(*[ca.vec(o.T) for o in ca_outputs])
    t_ca, f_ca = timed(lambda: ca.Function("f", [q_sx], [out_flat]), repeat=3)

    check(f_int(x), f_c(x), np.array(f_ca(x)).ravel())
    result["compile_s"] = {
        "kineverse_casadi": t_int,
        "kineverse_c_cold": t_c_cold,
        "kineverse_c_cached": t_c_warm,
        "plain_casadi_function": t_ca,
    }
    result["single_call_us"] = {
        "kineverse_casadi": per_call_us(lambda: f_int(x), 5000),
        "kineverse_c": per_call_us(lambda: f_c(x), 20000),
        "plain_casadi_function": per_call_us(lambda: f_ca(x), 5000),
    }
    f_map = f_ca.map(batch)
    xs_t = xs.T.copy()
    result["batch_ms"] = {
        "n": batch,
        "kineverse_casadi": timed(lambda: f_int.batch(xs), repeat=3)[0] * 1e3,
        "kineverse_c": timed(lambda: f_c.batch(xs), repeat=3)[0] * 1e3,
        "plain_casadi_map": timed(lambda: f_map(xs_t), repeat=3)[0] * 1e3,
    }
    result["instructions"] = {
        "kineverse": f_int._function.n_instructions(),
        "plain_casadi": f_ca.n_instructions(),
    }
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--joints", type=int, default=30)
    parser.add_argument("--batch", type=int, default=10000)
    args = parser.parse_args()
    n = args.joints

    t_kv, (qs, poses, jac) = timed(lambda: build_kineverse(n), repeat=5)
    t_ca, (q_sx, ca_poses, ca_jac) = timed(lambda: build_casadi(n), repeat=5)

    def check_poses(a, b, c):
        assert np.allclose(a, b) and np.allclose(a.ravel(), c)

    def check_jac(a, b, c):
        assert np.allclose(a, b) and np.allclose(a.ravel(), c)

    report = {
        "benchmark": "math",
        "joints": n,
        "build_s": {"kineverse_poses_and_jacobian": t_kv, "plain_casadi": t_ca},
        "link_poses": bench_case("poses", poses, ca_poses, qs, q_sx, args.batch, check_poses),
        "tip_jacobian": bench_case("jacobian", jac, [ca_jac], qs, q_sx, args.batch, check_jac),
    }

    # What custom gradient entries cost: the chain on a differential-drive base.
    from kineverse.demos.diffdrive import diff_drive_base

    base = diff_drive_base("bench_base")
    t_dd, (_, dd_poses, _) = timed(lambda: build_kineverse(n, base.motion()), repeat=3)
    wheels = [base.wheels[0], base.wheels[1]]
    t_grad, dd_jac = timed(
        lambda: km.jacobian(
            km.position_of(dd_poses[-1])[:3], [*wheels, *[q.derivative() for q in qs]]
        ),
        repeat=3,
    )
    t_plain_grad, _ = timed(
        lambda: km.jacobian(km.position_of(poses[-1])[:3], [q.derivative() for q in qs]),
        repeat=3,
    )
    report["custom_entries"] = {
        "build_chain_on_diffdrive_s": t_dd,
        "tip_jacobian_with_wheels_s": t_grad,
        "tip_jacobian_plain_chain_s": t_plain_grad,
        "jacobian_shape": list(dd_jac.shape),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
