"""The command's argument parser: its sub-commands, option types, and one-line usage errors."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import NoReturn

from ..sim.kinds import PLANT_KINDS, all_integrator_names
from .check import check
from .console import one_line
from .exits import EXIT_USAGE
from .listing import list_scenarios
from .run import run


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: the option, the problem, where to read more."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {one_line(message)} (see '{self.prog} --help')\n")


def _number(flag: str, unit: str, example: str, *, allow_zero: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number > 0 (or >= 0)."""
    bound = ">= 0" if allow_zero else "> 0"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number{unit}, got {text!r}; e.g. {flag} {example}") from None
        if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
            raise argparse.ArgumentTypeError(f"must be a finite number {bound}{unit}, got {text}; e.g. {flag} {example}")
        return value

    return parse


def _count(flag: str, example: str) -> Callable[[str], int]:
    """An argparse type: a whole number >= 1."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}; e.g. {flag} {example}") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text}; e.g. {flag} {example}")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    """The command's argument parser (its description: the `robot_containment.cli` docstring)."""
    parser = _Parser(prog="robot-containment", description=sys.modules[__package__].__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)
    command = sub.add_parser("run", help="simulate a scenario and write its results")
    command.add_argument("scenario", help="a shipped scenario name (see 'list') or a path to a .toml file")
    command.add_argument("--duration", type=_number("--duration", " [s]", "5"), help="[s] override the scenario's duration")
    command.add_argument("--dt", type=_number("--dt", " [s]", "0.001"), help="[s] override the integration step")
    command.add_argument("--integrator", choices=all_integrator_names(),
                         help="override the integrator: rk4, heun or euler step a pinocchio plant; MuJoCo's rk4, "
                              "euler, implicit or implicitfast a mujoco plant")
    command.add_argument("--control-period", type=_number("--control-period", " [s]", "0.005"),
                         help="[s] sample-and-hold control at this period (a multiple of dt)")
    command.add_argument("--log-every", type=_count("--log-every", "10"), default=1,
                         help="keep every N-th sample in trajectory.npz and the summary (saves memory on long runs)")
    command.add_argument("--plant", choices=list(PLANT_KINDS), help="the simulated plant (default: the scenario's)")
    command.add_argument("--strict", action="store_true",
                         help="fail (exit 2) when the storage-function balance shows an inaccurate run")
    command.add_argument("--out", help="results folder: new, empty, or earlier results of this command "
                                       "(default runs/<scenario>/)")
    command.add_argument("--no-plots", action="store_true", help="do not write figures/")
    command.add_argument("--viz", action="store_true", help="show the run live in a meshcat viewer (browser)")
    command.add_argument("--zmq-url", help="attach the viewer to a meshcat server you run (e.g. tcp://127.0.0.1:6000)")
    command.add_argument("--viz-rate", type=_number("--viz-rate", "", "1", allow_zero=True), default=1.0,
                         help="replay speed after the run (1 = real time, 0 = no replay)")
    command.add_argument("--viz-fps", type=_number("--viz-fps", " [1/s]", "25"), default=25.0,
                         help="[1/s] viewer updates per simulated second")
    command.add_argument("--html", help="write the run as one self-contained HTML animation to this file")
    command.add_argument("--html-fps", type=_number("--html-fps", " [1/s]", "20"), default=20.0,
                         help="[1/s] frames per second of the --html animation")
    command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show the traceback of an error")
    command.set_defaults(handler=run)
    checker = sub.add_parser("check", help="can each robot of a scenario hold its start pose? (before a run)")
    checker.add_argument("scenario", help="a shipped scenario name (see 'list') or a path to a .toml file")
    checker.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show the traceback of an error")
    checker.set_defaults(handler=check)
    lister = sub.add_parser("list", help="list the shipped scenarios and studies, and the examples")
    lister.set_defaults(handler=list_scenarios)
    from ..study.cli import add_parser as add_study_parser
    from .franka_sim import add_parser as add_franka_sim_parser

    add_study_parser(sub)
    add_franka_sim_parser(sub)
    return parser
