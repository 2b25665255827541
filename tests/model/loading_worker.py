"""A worker process that loads models one at a time, for tests of inputs that could crash
the interpreter (a segfault in C++ code kills only this process, not the test run).

Protocol: one JSON object per line on stdin, one JSON answer per line on the original stdout
(the library's own prints go to stderr). A request:

    {"source": <URDF text or path>, "frame": "tip", "axes": "xz", "kwargs": {...}}

The worker loads a `Robot`, runs `robot.update(q, qd)` at a mid-range configuration and
`pinocchio.crba` on the model, and answers

    {"outcome": "ok", "dof": n}                                   success
    {"outcome": "package", "type": "ModelError", "message": ...}   a RobotContainmentError
    {"outcome": "other", "type": "KeyError", "traceback": ...}    any other exception

A RuntimeWarning counts as an exception (numpy overflow or invalid values in our code).
{"segfault": true} makes the worker kill itself with SIGSEGV (to test the harness).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import traceback
import warnings


def run_case(request: dict) -> dict:
    """Load, build the robot, update it once and run CRBA; report the outcome."""
    import numpy as np
    import pinocchio as pin

    from robot_containment.errors import RobotContainmentError
    from robot_containment.model.robot import Robot

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            robot = Robot.load(request["source"], request["frame"], request["axes"], **request.get("kwargs", {}))
            lower, upper = robot.lower_limits, robot.upper_limits
            bounded = np.isfinite(lower) & np.isfinite(upper)
            low, high = np.where(bounded, lower, 0.0), np.where(bounded, upper, 0.0)
            q = np.where(bounded, 0.6 * low + 0.4 * high, 0.3)  # inside finite limits, 0.3 rad otherwise
            qd = np.full(robot.dof, 0.1)
            robot.update(q, qd)
            M = pin.crba(robot.model, robot.model.createData(), q)
            if not np.all(np.isfinite(M)):
                return {"outcome": "other", "type": "NonFiniteM", "traceback": f"M has non-finite entries: {M}"}
        return {"outcome": "ok", "dof": int(robot.dof)}
    except RobotContainmentError as exc:
        return {"outcome": "package", "type": type(exc).__name__, "message": str(exc)}
    except BaseException as exc:
        return {"outcome": "other", "type": type(exc).__name__, "traceback": traceback.format_exc()}


def main() -> None:
    """Serve requests until stdin closes."""
    answers = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)  # anything the libraries print goes to stderr, not into the answers
    sys.stdout = sys.stderr
    for line in sys.stdin:
        if not line.strip():
            continue
        request = json.loads(line)
        if request.get("segfault"):  # for the harness's own test: die as a crash in C code would
            os.kill(os.getpid(), signal.SIGSEGV)
        answers.write(json.dumps(run_case(request)) + "\n")
        answers.flush()


if __name__ == "__main__":
    main()
