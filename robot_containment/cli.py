"""`robot-containment`: run a scenario, write trajectory.npz, summary.json and figures.

    robot-containment run paper-sim
    robot-containment run my-scenario.toml --duration 5 --out runs/try --no-plots
    robot-containment list
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .errors import RobotContainmentError
from .analysis.summary import summarize
from .scenario.loading import load_scenario, shipped_scenarios
from .sim.loop import Result, simulate


class ProgressBar:
    """A one-line progress bar on a terminal; silent when the stream is not a terminal."""

    def __init__(self, stream=sys.stderr, width: int = 40, label: str = "") -> None:
        self.stream, self.width, self.label = stream, width, label
        self.enabled = hasattr(stream, "isatty") and stream.isatty()
        self.start = time.perf_counter()

    def __call__(self, k: int, total: int) -> None:
        if not self.enabled:
            return
        fraction = k / max(total, 1)
        filled = int(self.width * fraction)
        elapsed = time.perf_counter() - self.start
        eta = elapsed / fraction - elapsed if fraction > 0 else 0.0
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {100 * fraction:5.1f}%  {elapsed:5.1f} s elapsed, {eta:5.1f} s left")
        if k >= total:
            self.stream.write("\n")
        self.stream.flush()


def trajectory_arrays(result: Result) -> dict[str, np.ndarray]:
    """The arrays of `trajectory.npz`: t, per robot <name>_q/_qd/_X/_e/_tau_cmd/_tau_applied, V."""
    arrays = {"t": result.t, "V": result.V, "balance_residual": result.balance_residual}
    for log in result.robots:
        for key in ("q", "qd", "X", "X_ref", "e", "tau_cmd", "tau_applied"):
            arrays[f"{log.name}_{key}"] = getattr(log, key)
    for name, weights in result.weights.items():
        arrays[f"{name}_weights"] = weights
    return arrays


def write_outputs(out: Path, result: Result, summary: dict, plots: bool, title: str) -> None:
    """Write everything into a fresh sibling folder, then swap it in: all files or none."""
    out = out.resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = out.parent / f".{out.name}.partial-{os.getpid()}"
    old = out.parent / f".{out.name}.old-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    try:
        staging.mkdir()
        np.savez_compressed(staging / "trajectory.npz", **trajectory_arrays(result))
        if plots:
            from .viz.figures import write_figures

            write_figures(result, staging / "figures", title)
        (staging / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if out.exists():
            out.rename(old)
        staging.rename(out)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    duration = args.duration if args.duration is not None else scenario.duration
    dt = args.dt if args.dt is not None else scenario.dt
    integrator = args.integrator or scenario.integrator
    period = args.control_period if args.control_period is not None else scenario.control_period
    out = Path(args.out) if args.out else Path("runs") / scenario.name
    team = scenario.build_team()
    print(f"{scenario.name}: {len(team.leaders)} leaders, {'1 follower' if team.follower else 'no follower'}, "
          f"{duration:g} s at dt = {dt:g} s ({integrator}{f', control every {period:g} s' if period else ''})")
    progress = ProgressBar(label=scenario.name)
    viewer = _start_viewer(args, team, scenario, duration) if args.viz else None
    try:
        on_step = None
        if viewer is not None:
            from .viz.viewer import make_display_callback

            on_step = make_display_callback(viewer, dt, args.viz_fps)
        start = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = simulate(team, duration, dt, integrator, period, progress=progress, on_step=on_step)
            wall = time.perf_counter() - start
            summary = summarize(result, team, scenario.name, wall)
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
        write_outputs(out, result, summary, plots=not args.no_plots, title=scenario.name)
        _print_summary(summary, out)
        try:
            if viewer is not None and args.viz_rate > 0:
                print(f"replaying in the viewer at {args.viz_rate:g}x real time: {viewer.url}")
                viewer.play(result, rate=args.viz_rate, fps=args.viz_fps)
            if args.html:
                _write_html(args, team, scenario, duration, result)
        except KeyboardInterrupt:
            print(f"\ninterrupted; the run's results are complete in {out}", file=sys.stderr)
            return 130
    finally:
        if viewer is not None:
            viewer.close()
    return 0


def _start_viewer(args, team, scenario, duration):
    """The live viewer, or None with a clear message when it cannot start (the run goes on)."""
    from .viz.viewer import ContainmentViewer, ViewerError

    try:
        viewer = ContainmentViewer(team, zmq_url=args.zmq_url, side_by_side=float(scenario.viewer.get("side_by_side", 0.0)),
                                   duration=duration)
    except ViewerError as exc:
        print(f"viewer unavailable, running without it: {exc}", file=sys.stderr)
        return None
    print(f"viewer: open {viewer.url} in a browser")
    viewer.display([m.q0 for m in team.members], 0.0)
    return viewer


def _write_html(args, team, scenario, duration, result) -> None:
    from .viz.viewer import ContainmentViewer, ViewerError

    try:
        with ContainmentViewer(team, side_by_side=float(scenario.viewer.get("side_by_side", 0.0)), duration=duration) as rec:
            size = rec.write_html(result, args.html, fps=args.html_fps)
        print(f"recorded the run as {args.html} ({size / 1e6:.1f} MB, {args.html_fps:g} frames/s)")
    except ViewerError as exc:
        print(f"cannot record {args.html}: {exc}", file=sys.stderr)


def _print_summary(summary: dict, out: Path) -> None:
    print(f"wall time {summary['wall_time_s']:.2f} s for {summary['steps']} steps")
    for robot in summary["robots"]:
        final = list(robot["error_norm_at"].values())[-1]
        print(f"  {robot['role']:8s} {robot['name']:4s} |e| final {final:.3e} m, max |tau applied| "
              f"{max(robot['max_abs_applied_torque']):.3f} N m, saturated fraction {np.round(robot['saturated_fraction'], 4).tolist()}")
    if "containment" in summary:
        c = summary["containment"]
        print(f"  containment: hull distance final {c['hull_distance_final']:.3e} m, within 1 mm from "
              f"{c['within_1mm_of_hull_from_s']} s")
    s = summary["storage_function"]
    print(f"  storage function: V0 {s['V0']:.4f}, V final {s['V_final']:.4f}, max increase {s['max_increase']:.2e}, "
          f"balance residual max {s['balance_residual_max']:.2e}")
    print(f"written to {out}")


def _list(args: argparse.Namespace) -> int:
    for name, path in shipped_scenarios().items():
        print(f"{name:20s} {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="robot-containment", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate a scenario and write its results")
    run.add_argument("scenario", help="a shipped scenario name (see 'list') or a path to a .toml file")
    run.add_argument("--duration", type=float, help="[s] override the scenario's duration")
    run.add_argument("--dt", type=float, help="[s] override the integration step")
    run.add_argument("--integrator", choices=["rk4", "euler"], help="override the integrator")
    run.add_argument("--control-period", type=float, help="[s] sample-and-hold control at this period (a multiple of dt)")
    run.add_argument("--out", help="output folder (default runs/<scenario>/)")
    run.add_argument("--no-plots", action="store_true", help="do not write figures/")
    run.add_argument("--viz", action="store_true", help="show the run live in a meshcat viewer (browser)")
    run.add_argument("--zmq-url", help="attach the viewer to a meshcat server you run (e.g. tcp://127.0.0.1:6000)")
    run.add_argument("--viz-rate", type=float, default=1.0, help="replay speed after the run (1 = real time, 0 = no replay)")
    run.add_argument("--viz-fps", type=float, default=25.0, help="[1/s] viewer updates per simulated second")
    run.add_argument("--html", help="write the run as one self-contained HTML animation to this path")
    run.add_argument("--html-fps", type=float, default=20.0, help="[1/s] frames per second of the --html animation")
    run.set_defaults(handler=_run)
    lister = sub.add_parser("list", help="list the shipped scenarios")
    lister.set_defaults(handler=_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except RobotContainmentError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted: no results were written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
