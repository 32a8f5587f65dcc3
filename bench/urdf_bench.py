"""URDF loading time against the number of links (issue 17, item 6: linear, 10k links ≤ 2 s).

A synthetic tree of revolute joints (branching 3, a box visual and an inertial per link,
limits on every joint) of each size is loaded by Kineverse (``parse_urdf`` and the atomic
batch of tagged operations into a ``Model``) and, in the same run, by the peers: Pinocchio's
``buildModelFromXML`` (C++ urdfdom + model) and ElementTree parsing alone (the floor of any
Python loader). ``exponent`` is the slope of log(time) over log(links) between the two
largest sizes (1 = linear). Prints JSON.

    python bench/urdf_bench.py --json [--sizes 1000 3778 10000]
"""

from __future__ import annotations

import argparse
import json
import math
import time
import warnings
import xml.etree.ElementTree as ET

import pinocchio as pin

from kineverse.kinematics import load_urdf, parse_urdf
from kineverse.model import Model


def synthetic_urdf(links: int, branching: int = 3) -> str:
    out = ['<robot name="tree">', '<link name="l0"/>']
    for i in range(1, links):
        out.append(
            f'<link name="l{i}"><visual><geometry><box size="0.1 0.1 0.1"/></geometry>'
            '</visual><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" '
            'iyz="0" izz="1"/></inertial></link>'
        )
        out.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{(i - 1) // branching}"/>'
            f'<child link="l{i}"/><origin xyz="0.1 0 0" rpy="0 0 0.1"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        )
    out.append("</robot>")
    return "\n".join(out)


def timed(fn) -> tuple[float, object]:
    start = time.perf_counter()
    result = fn()
    return time.perf_counter() - start, result


def kineverse_load(text: str) -> dict[str, float]:
    """``load_urdf`` (parse + the batch into a model), and ``parse_urdf`` alone."""
    parse_s, _ = timed(lambda: parse_urdf(text))
    total_s, _ = timed(lambda: load_urdf(Model(), text, prefix="tree"))
    return {
        "parse_s": round(parse_s, 3),
        "build_s": round(total_s - parse_s, 3),
        "total_s": round(total_s, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 3778, 10000])
    parser.add_argument("--json", action="store_true", help="print JSON (the only output)")
    args = parser.parse_args()
    rows = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for n in args.sizes:
            text = synthetic_urdf(n)
            row = {"bytes": len(text), "kineverse": kineverse_load(text)}
            row["pinocchio_s"] = round(timed(lambda t=text: pin.buildModelFromXML(t))[0], 3)
            row["elementtree_s"] = round(timed(lambda t=text: ET.fromstring(t))[0], 3)
            rows[str(n)] = row
    sizes = sorted(args.sizes)
    result: dict[str, object] = {"links": rows}
    if len(sizes) >= 2:
        a, b = sizes[-2], sizes[-1]
        ta, tb = rows[str(a)]["kineverse"]["total_s"], rows[str(b)]["kineverse"]["total_s"]
        result["exponent"] = round(math.log(tb / ta) / math.log(b / a), 2)
        result["per_link_us"] = round(tb / b * 1e6, 1)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
