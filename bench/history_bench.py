"""History benchmark: an insertion at the start of one of three 100-operation chains versus
a full replay of the whole sequence, in the same run; plus save and load of the sequence.

Each chain is a sequence of operations that read and rewrite one path: with ``--values
numbers`` they add 1 to a number, with ``--values poses`` they multiply a symbolic 4×4 pose
by a joint transform (forward-kinematics-like work). Goal: the insertion re-runs only the
affected chain.

Run: ``python bench/history_bench.py --json [--chains 3] [--length 100] [--values numbers]``
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
import time

import kineverse.math as km
from kineverse.model import Append, Apply, Model, Path, Set

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _timing import median_time


def build_changes(chains: int, length: int, values: str) -> list:
    changes = []
    for c in range(chains):
        name = f"chain{c}"
        if values == "poses":
            changes.append(Append(f"{name}/0", Set(name, km.translation(0, 0, 0))))
            for i in range(1, length):
                joint = km.translation(0.1, 0, 0) @ km.rotation_z(km.Position(f"{name}/q{i}"))
                changes.append(Append(f"{name}/{i}", Apply(name, "matmul", (Path(name), joint))))
        else:
            changes.append(Append(f"{name}/0", Set(name, 0)))
            changes += [
                Append(f"{name}/{i}", Apply(name, "add", (Path(name), 1))) for i in range(1, length)
            ]
    return changes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    parser.add_argument("--chains", type=int, default=3)
    parser.add_argument("--length", type=int, default=100)
    parser.add_argument("--values", choices=["numbers", "poses"], default="numbers")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    model = Model()
    model.change(build_changes(args.chains, args.length, args.values))
    first = "chain0/0"
    extra = Set("chain0", 1) if args.values == "numbers" else Set("chain0", km.translation(1, 0, 0))

    # measure the insertion alone: insert, time, then remove (untimed) and repeat
    insert_times, rerun = [], 0
    for _ in range(args.repeat):
        start = time.perf_counter()
        stats = model.insert_after(first, "inserted", extra)
        insert_times.append(time.perf_counter() - start)
        rerun = stats.rerun
        model.remove("inserted")
    model.insert_after(first, "inserted", extra)
    replay_s = median_time(model.replay, args.repeat)
    full_ops = model.replay().stats.rerun
    save_s = median_time(lambda: json.dumps(model.save()), args.repeat)
    text = json.dumps(model.save())
    load_s = median_time(lambda: Model.load(json.loads(text)), args.repeat)

    report = {
        "insert_rerun_ops": rerun,
        "full_replay_ops": full_ops,
        "insert_s": statistics.median(insert_times),
        "full_replay_s": replay_s,
        "save_s": save_s,
        "load_s": load_s,
        "operations": len(model.tags),
        "values": args.values,
        "saved_bytes": len(text),
    }
    print(json.dumps(report) if args.json else json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
