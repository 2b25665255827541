"""Compare two benchmark reports of `benchmarks/run.py`: ratios side by side, regressions flagged.

    python benchmarks/compare.py before.json after.json [--tolerance 0.10]

A row is a REGRESSION when its median ratio to the floor grew by more than the tolerance
(relative); the exit status is 1 when there is one. Ratios, not times, are compared: both sides of
a ratio were timed interleaved in one process, so a slower or busier machine cancels out.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def rows(report: dict[str, Any]) -> dict[str, float]:
    table = {f"step {r['arm']}": r["ratio_median"] for r in report["steps"]}
    table.update({f"loop {r['run']}": r["ratio_median"] for r in report["loops"]})
    return table


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("before")
    parser.add_argument("after")
    parser.add_argument("--tolerance", type=float, default=0.10, help="relative growth of a ratio that is a regression")
    args = parser.parse_args()
    with open(args.before) as a, open(args.after) as b:
        before, after = rows(json.load(a)), rows(json.load(b))
    print(f"{'row':28s} {'ratio before':>12s} {'ratio after':>12s}")
    regressions = 0
    for name, ratio in after.items():
        old = before.get(name)
        if old is None:
            print(f"{name:28s} {'-':>12s} {ratio:12.2f}")
            continue
        flag = ""
        if ratio > old * (1.0 + args.tolerance):
            flag = "  REGRESSION"
            regressions += 1
        print(f"{name:28s} {old:12.2f} {ratio:12.2f}{flag}")
    return 1 if regressions else 0


if __name__ == "__main__":
    sys.exit(main())
