"""Compare two benchmark JSON files: `python benchmarks/compare.py before.json after.json`."""

import json
import sys


def main(before_path: str, after_path: str) -> None:
    before, after = (json.load(open(p)) for p in (before_path, after_path))
    print(f"{'arm':16s} {'ratio before':>12s} {'ratio after':>12s} {'ours us before':>15s} {'ours us after':>14s}")
    rows = {r["arm"]: r for r in before["steps"]}
    for row in after["steps"]:
        old = rows.get(row["arm"])
        if old is None:
            continue
        print(f"{row['arm']:16s} {old['ratio_to_floor']:12.2f} {row['ratio_to_floor']:12.2f} "
              f"{old['ours']['median_us']:15.2f} {row['ours']['median_us']:14.2f}")
    b, a = before["simulation"], after["simulation"]
    print(f"{'paper-sim run':16s} {b['ratio_to_floor']:12.2f} {a['ratio_to_floor']:12.2f} "
          f"{b['wall_s']:14.2f}s {a['wall_s']:13.2f}s")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python benchmarks/compare.py BEFORE.json AFTER.json")
    main(sys.argv[1], sys.argv[2])
