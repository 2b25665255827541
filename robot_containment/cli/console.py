"""What the command prints while and after it runs: the progress bar, grouped warnings, the summary."""

from __future__ import annotations

import math
import re
import sys
import time
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..analysis.adaptation import adaptation_line
from ..errors import RobotContainmentWarning


class Progress:
    """Progress of a run on a stream: a bar on a terminal, one line every 10 % otherwise.

    Silent for runs that end within `quiet_for_s` of wall time (short runs, tests).
    Called as progress(k, N) by the simulation.
    """

    def __init__(self, label: str = "", stream: TextIO | None = None, *, quiet_for_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic, tty: bool | None = None, width: int = 30) -> None:
        """Args:
            label: Shown before the bar or at the start of each line (the scenario name).
            stream: Where to write (default sys.stderr).
            quiet_for_s: [s] Show nothing before this much wall time has passed.
            clock: [s] The wall clock (a monotonic one; tests pass a fake).
            tty: Draw a bar (True) or lines (False); default: whether `stream` is a terminal.
            width: [characters] Width of the bar.
        """
        self.stream = stream if stream is not None else sys.stderr
        self.label, self.width, self.quiet_for_s, self.clock = label, width, quiet_for_s, clock
        self.tty = bool(tty if tty is not None else getattr(self.stream, "isatty", lambda: False)())
        self.start = clock()
        self.first: tuple[float, int] | None = None  # (time, step) of the first report: the rate is measured from it
        self.last_draw = -math.inf
        self.last_decile = -1
        self.drawn = False
        self.ended = False

    def __call__(self, k: int, total: int) -> None:
        """Report that step k of `total` is done."""
        now = self.clock()
        if self.first is None:
            self.first = (now, k)
        elapsed = now - self.start
        if elapsed < self.quiet_for_s or self.ended:
            return
        fraction = min(max(k / max(total, 1), 0.0), 1.0)
        since, first_k = self.first
        left = (total - k) * (now - since) / (k - first_k) if k > first_k else math.nan  # set-up time excluded
        done = k >= total
        if self.tty:
            if now - self.last_draw < 0.1 and not done:
                return
            filled = int(self.width * fraction)
            bar = "#" * filled + "-" * (self.width - filled)
            eta = f", {_seconds(left):>7} left" if math.isfinite(left) else ""
            self.stream.write(f"\r{self.label} [{bar}] {100 * fraction:5.1f} %  {elapsed:6.1f} s elapsed{eta}")
            self.last_draw, self.drawn = now, True
            if done:
                self.stream.write("\n")
                self.ended = True
        else:
            decile = int(10 * fraction + 1e-9)
            if decile <= self.last_decile:
                return
            self.last_decile = decile
            self.stream.write(f"{self.label}: {100 * fraction:3.0f} % of {total} steps, {elapsed:.1f} s elapsed"
                              + (f", about {_seconds(left)} left\n" if not done and math.isfinite(left) else "\n"))
            self.ended = done
        self.stream.flush()

    def finish(self) -> None:
        """End a bar that was drawn but not completed (an error or interrupt), so the next line starts clean."""
        if self.tty and self.drawn and not self.ended:
            self.stream.write("\n")
            self.stream.flush()
        self.ended = True


def _seconds(value: float) -> str:
    """A duration [s] for a person: tenths below 10 s ("0.4 s", never "0 s" for a part of a second)."""
    return f"{value:.1f} s" if value < 10 else f"{value:.0f} s"


_NUMBER = re.compile(r"(?<![A-Za-z_\d])[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


def one_line(text: object) -> str:
    """The text with every run of white space (newlines included) made one space."""
    return " ".join(str(text).split())


def group_warnings(caught: Iterable[warnings.WarningMessage]) -> list[str]:
    """One line per kind of warning, in order of first appearance; repeats are counted.

    Warnings of the same category, robot and text up to its numbers (times, values) form a group.

    Args:
        caught: Recorded warnings (e.g. `RunOutcome.warnings`).

    Returns:
        Lines such as "warning: <first message> (3 times)".
    """
    groups: dict[tuple[str, Any, str], list[str]] = {}
    for w in caught:
        text = one_line(w.message)
        if not issubclass(w.category, RobotContainmentWarning):
            text = f"{w.category.__name__}: {text}"
        key = (w.category.__name__, getattr(w.message, "robot", None), _NUMBER.sub("#", text))
        groups.setdefault(key, []).append(text)
    lines = []
    for texts in groups.values():
        line = f"warning: {texts[0]}"
        if len(texts) > 1:
            line += f" ({len(texts)} times)" if len(set(texts)) == 1 else f" (and {len(texts) - 1} more like it)"
        lines.append(line)
    return lines


def print_summary(summary: dict[str, Any], out: Path) -> None:
    """The summary's headline numbers, one line each, then where the results are."""
    print(f"wall time {summary['wall_time_s']:.2f} s for {summary['steps']} steps")
    for robot in summary["robots"]:
        final = list(robot["error_norm_at"].values())[-1]
        print(f"  {robot['role']:8s} {robot['name']:4s} |e| final {final:.3e} m, max |tau applied| "
              f"{max(robot['max_abs_applied_torque']):.3f} N m, saturated fraction "
              f"{np.round(robot['saturated_fraction'], 4).tolist()}")
        verdict = robot.get("verdict")
        if isinstance(verdict, dict) and verdict.get("kind") not in (None, "fine"):
            print(f"    {verdict['kind'].replace('_', ' ')}: {verdict['message']}")
    failed = {flag["robot"]: flag["message"] for flag in summary.get("flags", []) if flag.get("kind") == "adaptation"}
    rose = {note["robot"]: note["message"] for note in summary.get("notes", []) if note.get("kind") == "adaptation_rise"}
    for robot in summary["robots"]:
        if robot.get("adaptation"):
            print(adaptation_line(robot["name"], robot["adaptation"]))
            if robot["name"] in failed:
                print(f"    FAILED: {failed[robot['name']]}")
            elif robot["name"] in rose:
                print(f"    note: {rose[robot['name']]}")
    unproved = [note["robot"] for note in summary.get("notes", []) if note.get("kind") == "condition_10"]
    if unproved:
        print(f"  note: the paper's sufficient condition (10) does not certify {', '.join(unproved)} (sufficient, not "
              "necessary; summary.json 'notes' says why, docs: 'What the flags of a run mean')")
    followers = summary.get("followers") or ({"": summary["containment"]} if "containment" in summary else {})
    for name, c in followers.items():
        settle = c["within_1mm_of_hull_from_s"]
        within = "never within 1 mm" if settle is None else f"within 1 mm from {settle:.6g} s"
        print(f"  containment{f' of {name}' if name else ''}: hull distance final {c['hull_distance_final']:.3e} m, "
              f"{within}")
    s = summary["storage_function"]
    print(f"  storage function: V0 {s['V0']:.4f}, V final {s['V_final']:.4f}, max increase {s['max_increase']:.2e}, "
          f"balance residual max {s['balance_residual_max']:.2e}")
    accuracy = summary.get("accuracy")
    if isinstance(accuracy, dict) and {"ok", "relative", "tolerance"} <= set(accuracy):
        damped = accuracy.get("damped_fraction") or 0.0
        without = f", leaving out the {100 * damped:.1f} % of the run damped near singularities" if damped else ""
        if not accuracy.get("applicable", True):
            print(f"  accuracy: not checked ({accuracy.get('note', '')}); balance residual {accuracy['relative']:.2e} "
                  "of V0")
        elif accuracy["ok"]:
            print(f"  accuracy: the balance holds ({accuracy['relative']:.2e} of V0{without}, tolerance "
                  f"{accuracy['tolerance']:g})")
        else:
            advice = (f"; rerun with dt <= {accuracy['suggested_dt']:.2g} s" if accuracy.get("suggested_dt")
                      else "; rerun with a smaller dt")
            print(f"  accuracy: INACCURATE run, balance residual {accuracy['relative']:.2e} of V0{without} > "
                  f"tolerance {accuracy['tolerance']:g}{advice}")
    elif accuracy is not None:
        print(f"  accuracy: {one_line(accuracy)}")
    print(f"written to {out}")
