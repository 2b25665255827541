"""The one binding between Python objects and the compiled kernel (`_kernel`, built from the C
files of this folder; `kernel.h` lists them).

Only this module hands buffers to the kernel (and `estimates.py`, for the adaptive law's
estimates), and only it knows the keys of the specs the C code reads: the task map's
(`task_map_spec`), the law's (`LawBinding`) and the team integrator's (`stepper`, with its
`StepperMember` and the integrator's tableau). It reads the public
attributes of the objects it binds (`TaskGeometry`, `Tableau`), so it imports nothing of the
package above it.

The kernel reads M, C, g, the joint Jacobians and their rate, the joints' placements and the
plants' ABA output in place, so a copy instead of Pinocchio's live buffer would silently freeze
them: the first time a law or a compiled task map is bound to a Pinocchio data, the binding checks
that the arrays it passes are the buffers the algorithms write into (`require_live_data`). The
kernel acquires every array through the buffer protocol (float64, contiguity and length checked)
and holds it for its lifetime.

The constants of the kernel (status bits, modes of `Stepper.laws`, acceleration kinds, `DIVERGED`,
`CYCLE_MIN_STEP`, the size limits), the output layout, the buffer sizes and the log names come from
the kernel itself, so that each is written once.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from ..errors import ConfigurationError

try:
    from . import _kernel
except ImportError as exc:  # the source checkout of a non-editable install: the kernel is built into site-packages
    from pathlib import Path

    raise ImportError(
        f"the compiled kernel of robot_containment is not in {Path(__file__).parent}: this is a source checkout "
        "(imported because it is the current folder) while `pip install .` built the kernel into the installed "
        "copy; run from another folder, or install with `pip install -e .` to build it here") from exc

# ------------------------------------------------------------------ the kernel's constants
STATUS_DAMPED = _kernel.STATUS_DAMPED  # below the manipulability threshold: damped least squares
STATUS_NONFINITE = _kernel.STATUS_NONFINITE  # an input or output is not finite
STATUS_SINGULAR = _kernel.STATUS_SINGULAR  # J J^T not positive definite (no damping): refused
STATUS_LIMIT = _kernel.STATUS_LIMIT  # a joint-limit guard row is active
STATUS_CALLBACK = _kernel.STATUS_CALLBACK  # a Python callback raised
STATUS_SPEED = _kernel.STATUS_SPEED  # a velocity-guard row is active

MODE_CONTINUOUS = _kernel.MODE_CONTINUOUS  # `Stepper.laws`: continuous control
MODE_CONTROL = _kernel.MODE_CONTROL  # a control instant of sample-and-hold control (latch the torques)
MODE_HOLD = _kernel.MODE_HOLD  # between control instants (the held torques go to the plants)

ACCELERATIONS: dict[str, int] = {  # a follower's neighbours' task accelerations, by `Team.leader_acceleration`
    "model": _kernel.ACCELERATION_MODEL,  # J qdd + Jdot qd with qdd from the plants' aba
    "omit": _kernel.ACCELERATION_OMIT,  # Jdot qd alone
    "estimated": _kernel.ACCELERATION_ESTIMATED,  # the neighbours' estimate buffers
}

DIVERGED: float = _kernel.DIVERGED  # [rad, rad/s, J] a state entry this large means the integration diverged
CYCLE_MIN_STEP: float = _kernel.CYCLE_MIN_STEP  # a cycle's Newton line search stalls below this step fraction
MAX_STAGES = _kernel.MAX_STAGES  # stages of an explicit Runge-Kutta tableau
CUT_WIDTH = _kernel.CUT_WIDTH  # a row of `estimates.ParameterBounds.cuts`
CUTS_PER_BODY = _kernel.CUTS_PER_BODY  # the most cuts per body
MAX_FRAMES = _kernel.MAX_FRAMES  # task frames of one robot
MAX_TASK = _kernel.MAX_TASK  # task rows of one robot
MAX_MEMBERS = _kernel.MAX_MEMBERS  # robots of one team
MAX_NEIGHBOURS = _kernel.MAX_NEIGHBOURS  # neighbours of one follower

LOG_NAMES: tuple[str, ...] = tuple(_kernel.layout(1, 1, 1)["logs"])


@dataclass(frozen=True)
class Layout:
    """Where each signal lives in a law's output vector.

    Attributes:
        fields: name -> (offset, size); size -1 marks a scalar.
        out_size: Length of the output vector.
        work_size: Length of the kernel's scratch vector.
    """

    fields: dict[str, tuple[int, int]]
    out_size: int
    work_size: int

    def view(self, out: np.ndarray, name: str) -> np.ndarray:
        """A view of signal `name` in `out` (a 0-d view for scalars)."""
        offset, size = self.fields[name]
        return out[offset : offset + 1].reshape(()) if size < 0 else out[offset : offset + size]


def layout(dof: int, task_dim: int, frames: int) -> Layout:
    """The kernel's output layout for a robot of `dof` joints and `task_dim` task rows."""
    raw = _kernel.layout(dof, task_dim, frames)
    return Layout(dict(raw["fields"]), int(raw["out_size"]), int(raw["work_size"]))


def log_arrays(rows: int, dof: int, task_dim: int) -> dict[str, np.ndarray]:
    """Zeroed log arrays of `rows` rows for a robot of `dof` joints and `task_dim` task rows, by
    name in the order of `LOG_NAMES`: (rows, width) per vector signal, (rows,) per scalar."""
    widths = _kernel.layout(dof, task_dim, 1)["logs"]
    return {name: np.zeros(rows) if width < 0 else np.zeros((rows, width)) for name, width in widths.items()}


# ------------------------------------------------------------------ live buffers
def _address(array: np.ndarray) -> int:
    return int(array.__array_interface__["data"][0])


def _require_live(getter: Callable[[], np.ndarray], what: str) -> np.ndarray:
    first, second = getter(), getter()
    if not isinstance(first, np.ndarray) or _address(first) != _address(second) or first.dtype != np.float64:
        raise ConfigurationError(
            f"Pinocchio's {what} is not exposed as a live float64 buffer by this pinocchio version "
            f"({pin.__version__}); the compiled law cannot read it in place: please report it"
        )
    return first


def verify_live_data(model: pin.Model, data: pin.Data, joints: Sequence[int]) -> None:
    """Check that data.M, C, g, J, dJ and oMi[j] (j in `joints`) are the buffers that crba,
    computeGeneralizedGravity and computeCoriolisMatrix write in place (the check runs these
    algorithms on `data`, at random configurations).

    Raises:
        ConfigurationError: A buffer is a copy, so the kernel would read stale values.
    """
    held = {
        "data.M": _require_live(lambda: data.M, "data.M"),
        "data.C": _require_live(lambda: data.C, "data.C"),
        "data.g": _require_live(lambda: data.g, "data.g"),
        "data.J": _require_live(lambda: data.J, "data.J"),
        "data.dJ": _require_live(lambda: data.dJ, "data.dJ"),
    }
    for j in joints:

        def rotation(j: int = j) -> np.ndarray:
            return data.oMi[j].rotation

        def translation(j: int = j) -> np.ndarray:
            return data.oMi[j].translation

        held[f"data.oMi[{j}].rotation"] = _require_live(rotation, f"data.oMi[{j}].rotation")
        held[f"data.oMi[{j}].translation"] = _require_live(translation, f"data.oMi[{j}].translation")
    rng = np.random.default_rng(0)
    for _ in range(2):
        q = pin.neutral(model) + rng.uniform(-0.5, 0.5, model.nq)
        qd = rng.normal(size=model.nv)
        M = pin.crba(model, data, q).copy()
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        C = pin.computeCoriolisMatrix(model, data, q, qd).copy()
        fresh = {"data.M": M, "data.C": C, "data.g": g, "data.J": data.J.copy(), "data.dJ": data.dJ.copy()}
        for j in joints:
            fresh[f"data.oMi[{j}].rotation"] = data.oMi[j].rotation.copy()
            fresh[f"data.oMi[{j}].translation"] = data.oMi[j].translation.copy()
        for name, array in held.items():
            if not np.array_equal(array, fresh[name]):
                raise ConfigurationError(
                    f"Pinocchio's {name} held by the kernel did not follow the algorithm's update (a copy, not the "
                    f"live buffer) with pinocchio {pin.__version__}; please report it"
                )


# id(data) -> (a weak reference to the data, the joints checked); keyed by identity, since pin.Data's
# == compares contents (so a WeakKeyDictionary would not find a data again)
_LIVE: dict[int, tuple[weakref.ref[pin.Data], set[int]]] = {}


def require_live_data(model: pin.Model, data: pin.Data, joints: Sequence[int]) -> None:
    """`verify_live_data` once per Pinocchio data (and joint): the check the binding runs before it
    first hands `data`'s buffers to the kernel.

    Raises:
        ConfigurationError: A buffer is a copy.
    """
    key = id(data)
    entry = _LIVE.get(key)
    if entry is not None and entry[0]() is data and entry[1].issuperset(joints):
        return
    verify_live_data(model, data, joints)
    if entry is None or entry[0]() is not data:
        entry = (weakref.ref(data, lambda _: _LIVE.pop(key, None)), set())
        _LIVE[key] = entry
    entry[1].update(joints)


def verify_live_aba(model: pin.Model, data: pin.Data) -> np.ndarray:
    """data.ddq as the live buffer `aba` writes; returns it.

    Raises:
        ConfigurationError: data.ddq is a copy.
    """
    ddq = _require_live(lambda: data.ddq, "data.ddq")
    rng = np.random.default_rng(1)
    for _ in range(2):
        q = pin.neutral(model) + rng.uniform(-0.5, 0.5, model.nq)
        result = pin.aba(model, data, q, rng.normal(size=model.nv), rng.normal(size=model.nv))
        if not np.array_equal(result, ddq):
            raise ConfigurationError(
                f"Pinocchio's data.ddq did not follow aba's update with pinocchio {pin.__version__}; please report it"
            )
    return ddq


# ------------------------------------------------------------------ the task map
class TaskGeometry(Protocol):
    """What the binding reads of a task map (`model.task_map.TaskMap`): row `k * len(axis_index) + a`
    of X is world axis `axis_index[a]` of frame k, whose position is `offsets[k]` in the frame of
    joint `parent_joints[k]`, moved by the joints where `support[k]` is 1."""

    @property
    def model(self) -> pin.Model: ...
    @property
    def dof(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def frames(self) -> tuple[str, ...]: ...
    @property
    def axis_index(self) -> tuple[int, ...]: ...
    @property
    def parent_joints(self) -> tuple[int, ...]: ...
    @property
    def offsets(self) -> np.ndarray: ...  # (frames, 3) [m]
    @property
    def support(self) -> np.ndarray: ...  # (frames, dof) of 0 and 1


def task_map_spec(task: TaskGeometry, data: pin.Data) -> dict[str, Any]:
    """The spec of the compiled task map of `task` over `data`'s buffers (J, dJ, oMi), after the
    check that they are live."""
    require_live_data(task.model, data, task.parent_joints)
    return {
        "frames": len(task.frames),
        "axes": len(task.axis_index),
        "axis": tuple(int(a) for a in task.axis_index),
        "J": data.J,
        "dJ": data.dJ,
        "rotations": tuple(data.oMi[j].rotation for j in task.parent_joints),
        "translations": tuple(data.oMi[j].translation for j in task.parent_joints),
        "offsets": np.ascontiguousarray(task.offsets, dtype=float),
        "support": np.ascontiguousarray(task.support, dtype=float),
    }


class CompiledTaskMap:
    """X, J, Jdot of a task map at a state, by the compiled map (the law's arithmetic) on a
    Pinocchio data of its own.

    `at(q, qd)` runs `computeJointJacobiansTimeVariation` and then the compiled map; the arrays
    returned are this object's buffers (overwritten by the next call).
    """

    def __init__(self, task: TaskGeometry, data: pin.Data) -> None:
        self.task = task
        self.data = data
        self.X = np.zeros(task.dim)
        self.J = np.zeros((task.dim, task.dof))
        self.Jdot = np.zeros((task.dim, task.dof))
        self._kernel = _kernel.TaskMapKernel(task_map_spec(task, data), int(task.dof))

    def read(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X, J, Jdot from the data's current content (filled by an algorithm at (q, qd))."""
        self._kernel.evaluate(np.ascontiguousarray(qd, dtype=float), self.X, self.J, self.Jdot)
        return self.X, self.J, self.Jdot

    def at(self, model: pin.Model, q: np.ndarray, qd: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X [m], J, Jdot at (q, qd) (qd = 0 when not given)."""
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.zeros(self.task.dof) if qd is None else np.ascontiguousarray(qd, dtype=float)
        pin.computeJointJacobiansTimeVariation(model, self.data, q, qd)
        return self.read(qd)


# ------------------------------------------------------------------ the law
class LawBinding:
    """A compiled law over a robot's Pinocchio data and the controller's constants.

    Args:
        task: The robot's task map.
        data: The Pinocchio data the controller's algorithms fill (checked live when first bound).
        constants: phi, lam, b (task axes), sigma, limits (joints), H (n x n), c (n), guard_lower,
            guard_upper, guard_gain (joints: the limit rows' Phi = Lambda), guard_speed (joints: the
            velocity guard's bound on |zeta_j| [rad/s], inf for none), mu_max2, det_threshold.
        nonlinearity: None for b atan(e) in the kernel, or a callable `values(e) -> (P, dP)` for a
            user nonlinearity.

    Attributes:
        out: The output vector; `signal(name)` gives views of it.
        psi_extra: (2, n) Psi and Psi_dot of the Python sub-tasks, written before `evaluate`.
        friction: (3, n) rows b [N m s/rad], c [N m], v_c [rad/s]: the friction torque
            F(zeta)_i = b_i zeta_i + c_i tanh(zeta_i / v_c,i) that the law adds to G in Delta of (8),
            evaluated at zeta (the adaptive law's estimates, written before `evaluate`); b = c = 0
            (v_c = 1) by default.
        q, qd, ref: The law's own input buffers (`bind` copies into them).
    """

    def __init__(self, task: TaskGeometry, data: pin.Data, constants: dict[str, Any],
                 nonlinearity: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None) -> None:
        n, m = int(task.dof), int(task.dim)
        self.layout = layout(n, m, len(task.frames))
        self.out = np.zeros(self.layout.out_size)
        self.work = np.zeros(self.layout.work_size)
        self.psi_extra = np.zeros((2, n))
        self.friction = np.zeros((3, n))
        self.friction[2] = 1.0
        self.q, self.qd, self.ref = np.zeros(n), np.zeros(n), np.zeros((3, m))
        self._user_e, self._user_p = np.zeros(m), np.zeros((2, m))
        callback = None
        if nonlinearity is not None:
            user_e, user_p = self._user_e, self._user_p

            def callback() -> None:
                p, dp = nonlinearity(user_e)
                user_p[0], user_p[1] = p, dp

        spec = {
            "dof": n, "task_dim": m, "task": task_map_spec(task, data),
            "M": data.M, "C": data.C, "g": data.g, "friction": self.friction,
            "psi_extra": self.psi_extra, "user_e": self._user_e, "user_p": self._user_p,
            "out": self.out, "work": self.work, "in_q": self.q, "in_qd": self.qd, "in_ref": self.ref,
            "nonlinearity": callback,
        }
        for name in ("phi", "lam", "b", "sigma", "limits", "c", "guard_lower", "guard_upper", "guard_gain",
                     "guard_speed"):
            spec[name] = np.ascontiguousarray(constants[name], dtype=float)
        spec["H"] = np.ascontiguousarray(constants["H"], dtype=float)
        spec["mu_max2"] = float(constants["mu_max2"])
        spec["det_threshold"] = float(constants["det_threshold"])
        self._constants = spec  # keep every array alive (the kernel also holds them)
        self.law = _kernel.Law(spec)
        self.bind = self.law.bind
        self.evaluate = self.law.evaluate

    def signal(self, name: str) -> np.ndarray:
        """A view of output `name` (see `Layout`)."""
        return self.layout.view(self.out, name)


# ------------------------------------------------------------------ the team integrator
class Tableau(Protocol):
    """What the binding reads of an integrator (`sim.integrators.Integrator`): an explicit
    Butcher tableau, or the one-stage semi-implicit Euler step."""

    @property
    def a(self) -> Sequence[Sequence[float]]: ...
    @property
    def b(self) -> Sequence[float]: ...
    @property
    def semi_implicit(self) -> bool: ...


@dataclass(frozen=True)
class StepperMember:
    """The buffers of one team member that the compiled integrator reads and writes.

    Attributes:
        law: The member's compiled law.
        offset: Index of q in the team state (qd follows).
        acceleration: The neighbours' task accelerations, a key of `ACCELERATIONS`.
        held_cmd, held_applied: (n,) the sample-and-hold torques [N m].
        task_velocity: (m,) J qd, written by the laws.
        estimate: (m,) the estimated task acceleration the followers read ("estimated").
        tau_plant: (n,) the plant's input torque (applied torque plus friction) [N m].
        ddq: (n,) the plant's live aba output [rad/s^2].
        viscous, coulomb: (n,) the plant's friction [N m s/rad], [N m].
        ref: (3, m) X_ref, Xd_ref, Xdd_ref.
        harmonic: (4, m) offset, amplitude, rate, phase of a harmonic leader reference, or None.
        neighbours: Member indices of a follower's neighbours (empty for a leader).
        weights: (3, neighbours) a, a_dot, a_ddot, or None for a leader.
        logs: An object with one array attribute per name of `LOG_NAMES` (`log_arrays`' shapes).
    """

    law: LawBinding
    offset: int
    acceleration: str
    held_cmd: np.ndarray
    held_applied: np.ndarray
    task_velocity: np.ndarray
    estimate: np.ndarray
    tau_plant: np.ndarray
    ddq: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    ref: np.ndarray
    harmonic: np.ndarray | None
    neighbours: tuple[int, ...]
    weights: np.ndarray | None
    logs: object

    def spec(self) -> dict[str, Any]:
        """The member's spec for the kernel."""
        return {
            "law": self.law.law, "offset": int(self.offset), "acceleration": ACCELERATIONS[self.acceleration],
            "held_cmd": self.held_cmd, "held_applied": self.held_applied, "task_velocity": self.task_velocity,
            "estimate": self.estimate, "tau_plant": self.tau_plant, "ddq": self.ddq, "viscous": self.viscous,
            "coulomb": self.coulomb, "ref": self.ref, "harmonic": self.harmonic, "neighbours": self.neighbours,
            "weights": self.weights, "logs": tuple(getattr(self.logs, name) for name in LOG_NAMES),
        }


def stepper(members: Sequence[StepperMember], integrator: Tableau, blocks: Sequence[tuple[tuple[int, ...], bool]], *,
            x: np.ndarray, xs: np.ndarray, k: np.ndarray, storage_offset: int, rows: int, dt: float,
            coulomb_velocity: float) -> _kernel.Stepper:
    """The compiled team integrator.

    Args:
        members: The members, in team order.
        integrator: The method's tableau.
        blocks: The evaluation order: (member indices, cyclic) per block.
        x, xs: The state and the stage state [q_1, qd_1, ..., q_K, qd_K, W_1..W_K, D_1..D_K].
        k: (stages, state size) the stage derivatives.
        storage_offset: Index of W_1 in the state.
        rows: Rows of the logs.
        dt: [s] The step.
        coulomb_velocity: [rad/s] The velocity scale of the plants' smooth Coulomb friction.
    """
    return _kernel.Stepper({
        "members": tuple(member.spec() for member in members), "state_size": int(x.size), "rows": int(rows),
        "tableau_a": tuple(tuple(float(v) for v in row) for row in integrator.a),
        "tableau_b": tuple(float(v) for v in integrator.b), "semi_implicit": int(integrator.semi_implicit),
        "storage_offset": int(storage_offset), "dt": float(dt), "coulomb_velocity": float(coulomb_velocity),
        "x": x, "xs": xs, "k": k, "blocks": tuple((tuple(b), bool(cyclic)) for b, cyclic in blocks),
    })
