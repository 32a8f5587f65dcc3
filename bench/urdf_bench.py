"""URDF loading time against the number of links (issue 17, item 6: linear, 10k links ≤ 2 s).

A synthetic tree of revolute joints (branching 3, a box visual and an inertial per link,
limits on every joint) of each size is loaded by Kineverse (``parse_urdf`` and the atomic
batch of tagged operations into a ``Model``) and, in the same run, by the peers: Pinocchio's
``buildModelFromXML`` (C++ urdfdom + model) and ElementTree parsing alone (the floor of any
Python loader). ``exponent`` is the slope of log(time) over log(links) between the two
largest sizes (1 = linear). Each time is given as wall clock (``*_s``) and as the process'
CPU time (``*_cpu_s``): on a shared machine the wall clock mostly measures the other
processes. ``--varied`` draws every joint's origin, axis and limits at random (seeded), so
that nothing is shared between joints; ``--chain`` adds one chain (branching 1) of the
largest size; ``--mimic`` makes every joint after the first mimic the one before it (a
mimic chain as long as the robot, which resolving joint by joint made quadratic).
Pinocchio runs in a child process (it overflows its stack on deep chains: then
``pinocchio_error``). ``load_average`` is the 1-minute load when the run ended.

    python bench/urdf_bench.py --json [--sizes 1000 3778 10000] [--varied] [--chain] [--mimic]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import subprocess
import sys
import time
import warnings
import xml.etree.ElementTree as ET

from kineverse.kinematics import load_urdf, parse_urdf
from kineverse.model import Model


def synthetic_urdf(
    links: int, branching: int = 3, varied: bool = False, mimic: bool = False
) -> str:
    rng = random.Random(17)
    out = ['<robot name="tree">', '<link name="l0"/>']
    for i in range(1, links):
        origin, axis, lower, upper = 'xyz="0.1 0 0" rpy="0 0 0.1"', "0 0 1", -1.0, 1.0
        if varied:
            xyz = " ".join(f"{rng.uniform(-0.3, 0.3):.6f}" for _ in range(3))
            rpy = " ".join(f"{rng.uniform(-3.1, 3.1):.6f}" for _ in range(3))
            origin = f'xyz="{xyz}" rpy="{rpy}"'
            axis = " ".join(f"{rng.uniform(-1, 1):.6f}" for _ in range(3))
            lower, upper = -rng.uniform(0.1, 3.0), rng.uniform(0.1, 3.0)
        out.append(
            f'<link name="l{i}"><visual><geometry><box size="0.1 0.1 0.1"/></geometry>'
            '</visual><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" '
            'iyz="0" izz="1"/></inertial></link>'
        )
        out.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{(i - 1) // branching}"/>'
            f'<child link="l{i}"/><origin {origin}/><axis xyz="{axis}"/>'
            f'<limit lower="{lower:.6f}" upper="{upper:.6f}" effort="1" velocity="1"/>'
            + (f'<mimic joint="j{i - 1}"/>' if mimic and i > 1 else "")
            + "</joint>"
        )
    out.append("</robot>")
    return "\n".join(out)


def timed(fn) -> tuple[float, float, object]:
    """(wall seconds, CPU seconds, result)."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = fn()
    return time.perf_counter() - wall, time.process_time() - cpu, result


def kineverse_load(text: str) -> dict[str, float]:
    """``load_urdf`` (parse + the batch into a model), and ``parse_urdf`` alone."""
    parse_s, _, _ = timed(lambda: parse_urdf(text))
    model = Model()  # kept: freeing a 10k-link model is not part of loading it
    total_s, total_cpu, _ = timed(lambda: load_urdf(model, text, prefix="tree"))
    return {
        "parse_s": round(parse_s, 3),
        "build_s": round(total_s - parse_s, 3),
        "total_s": round(total_s, 3),
        "total_cpu_s": round(total_cpu, 3),
    }


_PINOCCHIO = """
import json, sys, time
import pinocchio
text = sys.stdin.read()
wall, cpu = time.perf_counter(), time.process_time()
pinocchio.buildModelFromXML(text)
print(json.dumps([time.perf_counter() - wall, time.process_time() - cpu]))
"""


def pinocchio_load(text: str) -> dict[str, object]:
    """Pinocchio in a child process: it overflows its stack on deep chains (SIGSEGV)."""
    done = subprocess.run(
        [sys.executable, "-c", _PINOCCHIO], input=text, capture_output=True, text=True
    )
    if done.returncode != 0:
        return {"pinocchio_error": f"exit status {done.returncode} (a negative one is a signal)"}
    wall, cpu = json.loads(done.stdout)
    return {"pinocchio_s": round(wall, 3), "pinocchio_cpu_s": round(cpu, 3)}


def row(text: str) -> dict[str, object]:
    et_s, et_cpu, _ = timed(lambda: ET.fromstring(text))
    return {
        "bytes": len(text),
        "kineverse": kineverse_load(text),
        **pinocchio_load(text),
        "elementtree_s": round(et_s, 3),
        "elementtree_cpu_s": round(et_cpu, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 3778, 10000])
    parser.add_argument("--varied", action="store_true", help="random origins, axes, limits")
    parser.add_argument("--chain", action="store_true", help="also a chain of the largest size")
    parser.add_argument("--mimic", action="store_true", help="each joint mimics the one before")
    parser.add_argument("--json", action="store_true", help="print JSON (the only output)")
    args = parser.parse_args()
    rows = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for n in args.sizes:
            rows[str(n)] = row(synthetic_urdf(n, varied=args.varied, mimic=args.mimic))
        sizes = sorted(args.sizes)
        result: dict[str, object] = {"varied": args.varied, "mimic": args.mimic, "links": rows}
        if args.chain:
            chain = synthetic_urdf(sizes[-1], 1, args.varied, args.mimic)
            result["chain"] = {str(sizes[-1]): row(chain)}
    if len(sizes) >= 2:
        a, b = sizes[-2], sizes[-1]
        ka, kb = rows[str(a)]["kineverse"], rows[str(b)]["kineverse"]  # type: ignore[index]
        result["exponent"] = round(math.log(kb["total_s"] / ka["total_s"]) / math.log(b / a), 2)
        result["exponent_cpu"] = round(
            math.log(kb["total_cpu_s"] / ka["total_cpu_s"]) / math.log(b / a), 2
        )
        result["per_link_us"] = round(kb["total_s"] / b * 1e6, 1)
        result["per_link_cpu_us"] = round(kb["total_cpu_s"] / b * 1e6, 1)
    result["load_average"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
