"""Benchmark (not a test): a 16-point study on a 2-worker LocalCluster against a 1-worker one.

Runs are interleaved in one process (1, 2, 1, 2, ...) so that drifts of the machine hit both alike;
the medians are reported. Each run starts its own cluster and writes into a fresh temporary folder.
Two times per run: end to end (`run_study`, cluster start-up included) and the compute phase (from
the cluster being ready to the last point stored).

    python benchmarks/study_scaling.py                 # 3 pairs, 16 full paper-sim runs (20 s simulated each)
    python benchmarks/study_scaling.py --pairs 5 --duration 5 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path


def study_file(folder: Path, points: int, duration_s: float) -> Path:
    """A grid study of `points` values of follower.lam on paper-sim, each `duration_s` long."""
    values = ", ".join(f"{0.5 + 0.1 * i:g}" for i in range(points))
    path = folder / "scaling.toml"
    path.write_text(f'name = "scaling"\nscenario = "paper-sim"\n[overrides]\nduration = {duration_s}\n'
                    f'[grid]\n"follower.lam" = [{values}]\n')
    return path


def timed_run(path: Path, workers: int) -> tuple[float, float]:
    """(end-to-end seconds, compute-phase seconds) of one study run on `workers` worker processes."""
    from robot_containment.study.runner import run_study

    ready: list[float] = []
    with tempfile.TemporaryDirectory() as out, open(os.devnull, "w") as quiet:
        start = time.perf_counter()
        report = run_study(path, Path(out) / "study", workers=workers, figures=False, stream=quiet,
                           on_executor=lambda _executor: ready.append(time.perf_counter()))
        end = time.perf_counter()
    assert report.computed == len(report.points) and report.failed == 0, "every point must run and succeed"
    return end - start, end - ready[0]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print (and optionally write) its numbers."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", type=int, default=3, help="interleaved (1 worker, 2 workers) pairs")
    parser.add_argument("--points", type=int, default=16)
    parser.add_argument("--duration", type=float, default=20.0, help="[s] simulated time per point (paper-sim: 20)")
    parser.add_argument("--json", help="write the numbers to this file")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        path = study_file(Path(folder), args.points, args.duration)
        times: dict[int, list[tuple[float, float]]] = {1: [], 2: []}
        loads: list[float] = []  # other processes on the machine distort the speed-up: report the load
        for pair in range(args.pairs):
            for workers in (1, 2):
                total, compute = timed_run(path, workers)
                times[workers].append((total, compute))
                loads.append(os.getloadavg()[0])
                print(f"pair {pair + 1}/{args.pairs}, {workers} worker(s): {total:6.2f} s end to end, "
                      f"{compute:6.2f} s computing (1-min load average after: {loads[-1]:.2f})", flush=True)
    med = {w: (statistics.median(t for t, _ in v), statistics.median(c for _, c in v)) for w, v in times.items()}
    result = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform()},
        "points": args.points, "duration_s": args.duration, "pairs": args.pairs,
        "median_end_to_end_s": {str(w): m[0] for w, m in med.items()},
        "median_compute_s": {str(w): m[1] for w, m in med.items()},
        "speedup_end_to_end": med[1][0] / med[2][0],
        "speedup_compute": med[1][1] / med[2][1],
        "runs": {str(w): v for w, v in times.items()},
        "load_average_after_each_run": loads,
    }
    print(f"\n{args.points} points x {args.duration:g} s, medians of {args.pairs}: 1 worker {med[1][0]:.2f} s, "
          f"2 workers {med[2][0]:.2f} s end to end -> speed-up {result['speedup_end_to_end']:.2f}x "
          f"(compute phase {result['speedup_compute']:.2f}x; target >= 1.7x)")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
