"""Forward-kinematics benchmark: Kineverse versus Pinocchio (and kv_lite) in one run.

(a) all link poses for one configuration, called from Python; (b) the end-effector
position Jacobian; (c) 10k configurations batched versus a Pinocchio loop; (d) URDF →
model → compiled C function, cold (empty cache) and cached. Pinocchio's figures include
copying every link pose into numpy, which is what a caller of (a) receives from Kineverse;
``pinocchio_fk_only`` is its bare ``framesForwardKinematics``. The kv_lite peer runs in a
virtual environment this script creates (``--kv-lite-venv``), because its PyPI
distribution is also named ``kineverse``.

Run: ``python bench/fk_bench.py --robot {pr2,tiago,fetch,kitchen} [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
import warnings

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import kineverse.math as km
from _peer_venv import peer_python
from _timing import per_call_us
from kineverse import assets
from kineverse.kinematics import ForwardKinematics, load_urdf
from kineverse.model import Model, escape_part

ROOT = pathlib.Path(__file__).resolve().parents[1]
DATA = assets.ROOT
ERD = (
    pathlib.Path(sysconfig.get_paths()["purelib"])
    / "cmeel.prefix"
    / "share"
    / "example-robot-data"
    / "robots"
)
ROBOTS = {
    "pr2": (ERD / "pr2_description/urdf/pr2.urdf", "r_gripper_tool_frame"),
    "tiago": (ERD / "tiago_description/robots/tiago.urdf", "arm_tool_link"),
    "fetch": (DATA / "fetch_description/robots/fetch.urdf", "gripper_link"),
    "kitchen": (
        DATA / "iai_kitchen/urdf_obj/IAI_kitchen.urdf",
        "sink_area_left_upper_drawer_handle",
    ),
}
KV_LITE = "kineverse==2026.8.21.0"


def load(urdf: pathlib.Path, cache: str) -> tuple[Model, ForwardKinematics, float]:
    os.environ["KINEVERSE_CACHE_DIR"] = cache
    start = time.perf_counter()
    model = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        path = load_urdf(model, urdf, prefix="robot")
    fk = ForwardKinematics(model, path, backend="c")
    return model, fk, time.perf_counter() - start


def pinocchio_q(pm, obj, values: dict) -> np.ndarray:
    q = pin.neutral(pm)
    for jid in range(1, pm.njoints):
        jm = pm.joints[jid]
        joint = obj.joints[escape_part(pm.names[jid])]
        pos = float(km.subs(km.as_expr(joint.position), values))
        if jm.nq == 1:
            q[jm.idx_q] = pos
        else:  # continuous: (cos, sin)
            q[jm.idx_q : jm.idx_q + 2] = np.cos(pos), np.sin(pos)
    return q


def graph_sizes(obj, fk: ForwardKinematics) -> dict:
    """Instructions of the compiled poses: shared tree prefixes versus every link's chain
    built separately from the root (CasADi does no common-subexpression elimination)."""
    joint_of = {j.child.name: j for j in obj.joints.values()}

    def chain(link: str):
        joints = []
        while link in joint_of:
            joints.append(joint_of[link])
            link = joint_of[link].parent.name
        pose = np.eye(4)
        for joint in reversed(joints):
            pose = pose @ joint.transform()  # fresh expressions for every link
        return pose

    separate = km.compile([chain(name) for name in fk.links], fk.symbols)
    return {
        "shared_prefixes": fk.function._function.n_instructions(),
        "separate_chains": separate._function.n_instructions(),
    }


def kv_lite(urdf: pathlib.Path, ee: str, venv: pathlib.Path) -> dict:
    try:
        python = peer_python("kv_lite", [KV_LITE], venv=venv)
        out = subprocess.run(
            [str(python), str(ROOT / "bench" / "_kv_lite_peer.py"), str(urdf), ee],
            check=True,
            capture_output=True,
            text=True,
        )
        return json.loads(out.stdout.strip().splitlines()[-1])
    except (OSError, subprocess.SubprocessError, ValueError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        return {"error": f"kv_lite peer unavailable: {str(detail)[-300:]}"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", choices=sorted(ROBOTS), default="pr2")
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--batch", type=int, default=10_000)
    parser.add_argument(
        "--kv-lite-venv",
        type=pathlib.Path,
        default=pathlib.Path.home() / ".cache" / "kineverse" / "kv_lite_venv",
    )
    parser.add_argument("--no-kv-lite", action="store_true", help="skip the kv_lite peer")
    args = parser.parse_args()
    urdf, ee = ROBOTS[args.robot]

    cache = tempfile.mkdtemp(prefix="kv-fk-bench-")
    _, _, cold = load(urdf, cache)
    model, fk, cached = load(urdf, cache)
    obj = model.get("robot")

    ee_pose = model.get(f"robot/links/{escape_part(ee)}/pose")
    dofs = [s for s in fk.symbols]
    jac = km.compile(
        km.jacobian(km.position_of(ee_pose)[:3], [s.derivative() for s in dofs]), dofs, backend="c"
    )

    pm = pin.buildModelFromUrdf(str(urdf))
    pd = pm.createData()
    bodies = [i for i, f in enumerate(pm.frames) if f.type == pin.FrameType.BODY]
    names = [escape_part(pm.frames[i].name) for i in bodies]
    ee_id = pm.getFrameId(ee)

    rng = np.random.default_rng(0)
    configs = rng.uniform(-1.0, 1.0, (args.batch, len(fk.symbols)))
    pin_configs = [
        pinocchio_q(pm, obj, dict(zip(fk.symbols, c, strict=True)))
        for c in configs[: min(args.batch, 10_000)]
    ]

    def pin_all_poses(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(pm, pd, q)
        return np.array([pd.oMf[i].homogeneous for i in bodies])

    error = 0.0
    order = [fk.links.index(n) for n in names]
    for c, qp in zip(configs[:20], pin_configs[:20], strict=True):
        error = max(error, float(np.abs(fk(c)[order] - pin_all_poses(qp)).max()))

    x, qp = configs[0], pin_configs[0]
    fk_us = {
        "kineverse": per_call_us(lambda: fk(x), 20_000),
        "pinocchio": per_call_us(lambda: pin_all_poses(qp), 2_000),
        "pinocchio_fk_only": per_call_us(lambda: pin.framesForwardKinematics(pm, pd, qp), 5_000),
    }
    jacobian_us = {
        "kineverse": per_call_us(lambda: jac(x), 20_000),
        "pinocchio": per_call_us(
            lambda: pin.computeFrameJacobian(
                pm, pd, qp, ee_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )[:3],
            5_000,
        ),
    }

    def timed(fn) -> float:
        start = time.perf_counter()
        fn()
        return time.perf_counter() - start

    # a fresh (N, links·16) result pays page faults on first touch; report both
    batch_first = timed(lambda: fk.batch(configs))
    buffer = np.empty((len(configs), fk.function.n_out))
    batch_kv = statistics.median(timed(lambda: fk.batch(configs, out=buffer)) for _ in range(5))
    scale = args.batch / len(pin_configs)
    batch_pin = timed(lambda: [pin_all_poses(q) for q in pin_configs]) * scale
    batch_pin_fk = (
        timed(lambda: [pin.framesForwardKinematics(pm, pd, q) for q in pin_configs]) * scale
    )

    if not args.no_kv_lite:
        peer = kv_lite(urdf, ee, args.kv_lite_venv)
        fk_us["kv_lite"] = peer.get("fk_us")
        jacobian_us["kv_lite"] = peer.get("jacobian_us")
        if "error" in peer:
            fk_us["kv_lite_error"] = peer["error"]

    report = {
        "graph_instructions": graph_sizes(obj, fk),
        "robot": args.robot,
        "links": len(fk.links),
        "dof": len(fk.symbols),
        "fk_us": fk_us,
        "jacobian_us": jacobian_us,
        "batch10k_s": {
            "kineverse": batch_kv,
            "kineverse_fresh_array": batch_first,
            "pinocchio_loop": batch_pin,
            "pinocchio_loop_fk_only": batch_pin_fk,
            "n": args.batch,
        },
        "build_s": {"cold": cold, "cached": cached},
        "max_abs_error_vs_pinocchio": error,
    }
    print(json.dumps(report) if args.json else json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
