"""The log of a run on Franka arms: the `LoopLog` columns on the robot's clock, plus what the robots report.

One row per cycle run. The time of a row is the robot time since the motion started (the sum of
libfranka's `Duration`s of the first arm); `cycle` counts robot periods (1 ms), so it jumps over
the states that got no command of ours (`skipped`). Wall-clock columns (`wake`, `latency`,
`compute`, `busy`) say how long this process took. Per arm: the state read (q, dq, O_T_EE, the
measured torque tau_J, the command the robot received tau_J_d), the total torque the target asked
for (`tau_computed`), the gravity G(q) taken off and the command sent (`tau_sent`).

`save(path)` writes the log as one .npz file, completely or not at all (a temporary file in the
same folder, renamed over the target), and refuses to replace a file it did not write.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ...errors import OutputError
from ...results import check_output_file
from .. import LoopLog
from .command import PERIOD

FORMAT = "robot_containment franka log 1"
"""The marker a saved log carries (how `save` recognises a file it may replace)."""
SCALARS = ("cycle", "t", "wake", "latency", "compute", "busy", "late", "skipped")
PER_ARM = ("q", "qd", "tau_computed", "tau_sent", "robot_time", "pose", "tau_J", "tau_J_d", "gravity")
CHUNK = 4096  # rows per block of the recorder


@dataclass
class FrankaLog(LoopLog):
    """What a `FrankaLoop.run` did (module docstring); `LoopLog`'s columns plus, per arm:

    Attributes:
        addresses: The robots' addresses, in the order of the per-arm lists.
        robot_time: Each arm's own robot time since its motion started (N,) [s].
        pose: O_T_EE as the robot reports it (N, 4, 4), in its base frame [m].
        tau_J: The measured joint torques (N, 7) [N m].
        tau_J_d: The commanded torques the robot reports (N, 7) [N m]: what it received.
        gravity: The model's G(q) taken off the total torque (N, 7) [N m].
        ramp_cycles: Cycles spent ramping to zero added torque after the last row.
        error: The one-line reason when the run ended on a failure (e.g. a lost connection), else "".
        deadlines: The robot periods that passed (1 ms each), those without a command included.
    """

    deadlines: int = 0
    addresses: list[str] = field(default_factory=list)
    robot_time: list[np.ndarray] = field(default_factory=list)
    pose: list[np.ndarray] = field(default_factory=list)
    tau_J: list[np.ndarray] = field(default_factory=list)
    tau_J_d: list[np.ndarray] = field(default_factory=list)
    gravity: list[np.ndarray] = field(default_factory=list)
    ramp_cycles: int = 0
    error: str = ""

    @property
    def total_torque(self) -> list[np.ndarray]:
        """Per arm, the total joint torque the commands make with the model's gravity: tau_sent + G [N m]."""
        return [sent + g for sent, g in zip(self.tau_sent, self.gravity)]

    def command_rate(self) -> list[np.ndarray]:
        """Per arm, the rate of the command the robot applied (tau_J_d, what its rate check sees):
        |change between two states read| / (robot time between them) (N - 1, 7) [N m/s]."""
        return [np.abs(np.diff(applied, axis=0)) / np.maximum(np.diff(t), PERIOD)[:, None]
                for applied, t in zip(self.tau_J_d, self.robot_time)]

    def summary(self) -> dict[str, float | int | str]:
        """The run on the robot's clock and the wall clock: commands per robot second, robot periods
        without a command of ours (per cycle the most any arm missed, summed; per robot:
        `skipped_per_robot`), the largest rate of the command the robot applied and the timing of this process."""
        span = float(self.t[-1] - self.t[0]) if self.cycles > 1 else 0.0
        wall = float(self.wake[-1] - self.wake[0]) if self.cycles > 1 else 0.0
        rates = [float(r.max()) if r.size else 0.0 for r in self.command_rate()]
        return {
            "arms": len(self.addresses),
            "cycles": self.cycles,
            "robot_time_s": float(self.t[-1]) if self.cycles else 0.0,
            "commands_per_robot_second": (self.cycles - 1) / span if span > 0 else 0.0,
            "cycles_per_wall_second": (self.cycles - 1) / wall if wall > 0 else 0.0,
            "skipped_states": int(np.sum(self.skipped)),
            "skipped_fraction": float(np.sum(self.skipped) / max(1, int(self.cycle[-1]) + 1)) if self.cycles else 0.0,
            "late_cycles": int(np.count_nonzero(self.late)),
            "max_command_rate_Nm_per_s": max(rates, default=0.0),
            "latency_mean_s": float(np.mean(self.latency)) if self.cycles else 0.0,
            "latency_max_s": float(np.max(self.latency)) if self.cycles else 0.0,
            "compute_mean_s": float(np.mean(self.compute)) if self.cycles else 0.0,
            "compute_max_s": float(np.max(self.compute)) if self.cycles else 0.0,
            "ramp_cycles": self.ramp_cycles,
            "stop_reason": self.stop_reason,
        }

    def skipped_per_robot(self) -> list[int]:
        """Per arm, the robot states that came without a command of ours in between (the gaps of
        its own robot time beyond one period). `skipped` counts, per cycle, the most any arm missed."""
        return [int(np.sum(np.maximum(np.rint(np.diff(t) / (1.0 / self.rate_hz)) - 1, 0))) if t.size > 1 else 0
                for t in self.robot_time]

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the log to `path` (.npz), completely or not at all.

        Raises:
            OutputError: `path` is a folder, a file this package did not write, or not writable.
        """
        target = check_log_path(path)
        arrays: dict[str, Any] = {"format": np.array(FORMAT), "meta": np.array(json.dumps(self._meta()))}
        for name in SCALARS:
            arrays[name] = getattr(self, name)
        for name in PER_ARM:
            for i, values in enumerate(getattr(self, name)):
                arrays[f"{name}/{i}"] = values
        temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
        try:
            with open(temporary, "wb") as handle:
                np.savez(handle, **arrays)
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(temporary, target)
        except OSError as exc:
            temporary.unlink(missing_ok=True)
            raise OutputError(f"log {target}: cannot write it ({exc.strerror or exc}); choose a writable place",
                              key="log_path", value=str(target)) from exc
        except BaseException:
            temporary.unlink(missing_ok=True)
            raise
        return target

    def _meta(self) -> dict[str, Any]:
        return {"rate_hz": self.rate_hz, "watchdog": self.watchdog, "late_after": self.late_after,
                "addresses": self.addresses, "ramp_cycles": self.ramp_cycles, "stop_reason": self.stop_reason,
                "error": self.error}

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> FrankaLog:
        """A log written by `save`.

        Raises:
            OutputError: The file is not such a log.
        """
        if not is_franka_log(Path(path)):
            raise OutputError(f"{path} is not a log written by FrankaLog.save", key="path", value=str(path))
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
            log = cls(rate_hz=meta["rate_hz"], watchdog=meta["watchdog"], late_after=meta["late_after"],
                      addresses=list(meta["addresses"]), ramp_cycles=meta["ramp_cycles"],
                      stop_reason=meta["stop_reason"], error=meta["error"])
            for name in SCALARS:
                setattr(log, name, data[name])
            for name in PER_ARM:  # a run that ended before its first cycle has no rows
                setattr(log, name, [data[f"{name}/{i}"] for i in range(len(log.addresses)) if f"{name}/{i}" in data.files])
        return log


def is_franka_log(path: Path) -> bool:
    """True when `path` is an .npz file that `FrankaLog.save` wrote."""
    try:
        with np.load(path) as data:
            return "format" in data.files and str(data["format"]) == FORMAT
    except (OSError, ValueError, EOFError):
        return False


def check_log_path(path: str | os.PathLike[str]) -> Path:
    """`path` as the absolute path of a log file that may be written (before a run).

    Raises:
        OutputError: A folder, a file this package did not write, or a place that is not writable.
    """
    return check_output_file(path, flag="log_path", is_ours=is_franka_log)


class Recorder:
    """The rows of a `FrankaLog`, in blocks of `CHUNK` rows (no copy while recording)."""

    def __init__(self) -> None:
        self.n = 0
        self._blocks: dict[str, list[np.ndarray]] = {}

    def put(self, row: Mapping[str, ArrayLike]) -> None:
        """Add one row: a value per column (the columns and their shapes are those of the first row)."""
        k = self.n % CHUNK
        for name, value in row.items():
            if k == 0:
                first = np.asarray(value)
                self._blocks.setdefault(name, []).append(np.empty((CHUNK,) + first.shape, dtype=first.dtype))
            self._blocks[name][-1][k] = value
        self.n += 1

    def column(self, name: str) -> np.ndarray:
        """The rows of one column, trimmed (a new array)."""
        return np.concatenate(self._blocks[name])[: self.n]

    def finish(self, log: FrankaLog, arms: int) -> None:
        """Copy the rows into `log` (columns "<name>" and "<name>/<arm>")."""
        if self.n == 0:
            return
        for name in SCALARS:
            setattr(log, name, self.column(name))
        for name in PER_ARM:
            setattr(log, name, [self.column(f"{name}/{i}") for i in range(arms)])
        log.deadlines = int(log.cycle[-1]) + 1

