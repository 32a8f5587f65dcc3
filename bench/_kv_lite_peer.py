"""Peer measurement run inside a separate virtual environment holding kv_lite (the PyPI
distribution ``kineverse`` 2026.8.21.0, the thesis author's rewrite, which installs as
``kv_lite`` and whose distribution name collides with ours). Prints one JSON object.

Usage: python _kv_lite_peer.py URDF EE_LINK
"""

import contextlib
import io
import json
import sys

import numpy as np

from _timing import per_call_us  # beside this script: no kineverse import needed

with contextlib.redirect_stdout(io.StringIO()):  # it prints a note when ROS is missing
    import kv_lite as kv


def main():
    urdf, ee = sys.argv[1], sys.argv[2]
    model = kv.Model()
    with open(urdf) as f:
        robot = kv.urdf.load_urdf(model, f.read())
    root = robot.root_link
    poses = kv.gm.stack([robot.get_fk(link, root).transform for link in robot.links], 0)
    q = list(poses.ordered_symbols) if hasattr(poses, "ordered_symbols") else robot.q
    x = np.random.default_rng(0).uniform(-1, 1, len(q))
    poses.unchecked_eval(x)  # compile
    tip = robot.get_fk(ee, root).transform[:3, 3]
    jac = tip.jacobian(robot.q)
    xj = np.random.default_rng(0).uniform(-1, 1, len(jac.ordered_symbols))
    jac.unchecked_eval(xj)
    print(
        json.dumps(
            {
                "fk_us": per_call_us(lambda: poses.unchecked_eval(x), 2000),
                "jacobian_us": per_call_us(lambda: jac.unchecked_eval(xj), 2000),
                "links": len(robot.links),
            }
        )
    )


if __name__ == "__main__":
    main()
