"""Checks of a built `pin.Model` before the controller uses it, of the physical quantities
they rest on (rotational inertias, rigid transforms) and of a `Robot`'s list of task frames.

`validate_model` checks a built (reduced) model: one-coordinate joints only, finite placements,
body masses and inertias, limits, efforts, armature, and a joint-space inertia matrix M that
is not singular (at two generic configurations). Point-mass bodies (mass > 0, zero inertia,
e.g. force-torque sensor frames of TALOS, TIAGo and Baxter) are physically valid limits, so an
inertia must be positive *semi*-definite; whether M is positive definite is checked on M.

Every check but the one on M is one pass over the joints and frames. The check on M needs a
`pinocchio.Data`, whose size grows like nv^3 (`data_bytes`): a model whose `Robot` cannot hold
its Data in this machine's memory is refused first (`check_data_size`), in one line, instead of
taking minutes and ending the process for lack of memory. ::

    validate_model(reduced_model, "arm.urdf", name="arm")
    inertia_problem(np.diag([1.0, 1.0, 3.0]))    # "violates the triangle inequality: ..."
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ConfigurationError, ModelError, TaskFrameError
from ..validate import problem_of, unique_names
from .inertia import mass_matrix
from .joint_selection import unsupported_joint_error

# Relative tolerance for the inertia checks: URDF files print inertias with 6-8 digits, and a
# slender rod sits exactly on the triangle inequality's boundary.
INERTIA_RTOL = 1e-6
# M counts as singular when its smallest eigenvalue is below this fraction of its largest.
SINGULAR_M_RTOL = 1e-12
# A pinocchio.Data holds four nv x nv x nv tensors of 8-byte floats (the second-order derivatives
# d2tau_dqdq, d2tau_dvdv, d2tau_dqdv and d2tau_dadq), allocated and zeroed when it is created.
DATA_TENSORS = 4
# A Robot holds this many pinocchio.Data of its model (the live buffers, its kinematics, its gravity).
ROBOT_DATA_COPIES = 3
# Pinocchio joints with one coordinate (nq == nv == 1) the controller handles.
ONE_COORDINATE_JOINTS = (
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
)


def inertia_problem(inertia: np.ndarray) -> str | None:
    """Why a rotational inertia [kg m^2] about the centre of mass is not physical, or None.

    It must be finite, symmetric, positive semi-definite and its principal moments must satisfy
    the triangle inequality (I1 + I2 >= I3 for every ordering), each within `INERTIA_RTOL` of the
    trace.

    Args:
        inertia: A 3x3 matrix.

    Returns:
        A phrase for a message ("has a negative principal moment -0.1 kg m^2", ...), or None.
    """
    inertia = np.asarray(inertia, dtype=float)
    if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
        return "is not a finite 3x3 matrix"
    scale = max(float(np.abs(inertia).max()), 1e-300)
    if np.abs(inertia - inertia.T).max() > INERTIA_RTOL * scale:
        return "is not symmetric"
    moments = np.linalg.eigvalsh(inertia)
    tolerance = INERTIA_RTOL * max(float(np.abs(moments).sum()), 1e-300)
    if moments[0] < -tolerance:
        return (f"is not positive semi-definite: its principal moments are {np.array2string(moments, precision=4)} "
                "kg m^2")
    if moments[0] + moments[1] < moments[2] - tolerance:
        return (f"violates the triangle inequality: principal moments {np.array2string(moments, precision=4)} "
                f"kg m^2 have I1 + I2 = {moments[0] + moments[1]:.4g} < I3 = {moments[2]:.4g}, which no rigid body has")
    return None


def body_links(model: pin.Model) -> list[str]:
    """For each joint id, the name of the first link Pinocchio attached to it (the joint's own
    name when it carries no body frame), for messages; one pass over the frames."""
    links = list(model.names)
    attached = [False] * model.njoints
    for frame in model.frames:
        joint = frame.parentJoint
        if frame.type == pin.FrameType.BODY and not attached[joint]:
            links[joint], attached[joint] = frame.name, True
    return links


def data_bytes(nv: int) -> int:
    """The memory [bytes] of one `pinocchio.Data` of a model with `nv` coordinates, counting its
    nv^3 tensors only (a lower bound: the rest grows like nv^2)."""
    return 8 * DATA_TENSORS * nv**3


def physical_memory() -> int | None:
    """The machine's physical memory [bytes], or None where the system does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def check_data_size(nv: int, source: str, *, name: str | None = None) -> None:
    """Refuse a model whose `Robot` cannot be held in this machine's memory, before any
    `pinocchio.Data` of it is created (creating them would take minutes, then end the process
    for lack of memory).

    Args:
        nv: The number of coordinates the controller keeps.
        source: Where the model came from, for the message.
        name: The robot's name (the error's `robot=`).

    Raises:
        ModelError: `ROBOT_DATA_COPIES` Data of `data_bytes(nv)` each exceed the physical memory.
    """
    memory = physical_memory()
    needed = ROBOT_DATA_COPIES * data_bytes(nv)
    if memory is not None and needed > memory:
        raise ModelError(f"{source}: a Robot of {nv} joints needs at least {needed / 1e9:.3g} GB, more than this "
                         f"machine's {memory / 1e9:.3g} GB: each pinocchio.Data holds {DATA_TENSORS} nv x nv x nv tensors "
                         f"of second-order derivatives ({data_bytes(nv) / 1e9:.3g} GB at nv = {nv}) and a Robot holds "
                         f"{ROBOT_DATA_COPIES}; keep fewer joints (joints=[...] or locked_joints=[...])", robot=name,
                         value=nv, key="joints")


def generic_configurations(model: pin.Model, count: int = 2, seed: int = 7) -> list[np.ndarray]:
    """`count` deterministic configurations of a one-coordinate-joint model, inside finite limits
    (between 20 % and 80 % of the range) or in [-pi, pi] for unbounded joints.

    Args:
        model: A model with nq == nv.
        count: How many.
        seed: The random seed.

    Returns:
        The configurations.
    """
    rng = np.random.default_rng(seed)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    bounded = np.isfinite(lower) & np.isfinite(upper) & (upper > lower)
    out = []
    for _ in range(count):
        u = rng.uniform(0.2, 0.8, model.nq)
        q = np.where(bounded, np.where(bounded, lower, 0.0) + u * np.where(bounded, upper - lower, 0.0),
                     (2 * u - 1) * np.pi)
        out.append(q)
    return out


def validate_model(model: pin.Model, source: str, *, name: str | None = None) -> None:
    """Check a built `pin.Model` before the controller uses it.

    Args:
        model: The model (after locking).
        source: Where it came from, for messages.
        name: The robot's name (the errors' `robot=`).

    Raises:
        ModelError: No movable joint; a joint with more than one coordinate (a floating base
            included, with the fix); non-finite joint placements, gravity, limits or armature;
            a body with a negative or non-finite mass or an unphysical inertia; lower > upper;
            a negative or NaN effort; a joint that moves no mass; a model too large for this
            machine's memory (`check_data_size`); M singular at two generic configurations.
    """
    names = list(model.names)[1:]

    def fail(text: str, **kwargs: Any) -> ModelError:
        return ModelError(f"{source}: {text}", robot=name, **kwargs)

    if model.njoints < 2 or model.nv == 0:
        raise fail("has no movable joint left, so there is nothing to control; keep at least one revolute, "
                   "continuous or prismatic joint")
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind not in ONE_COORDINATE_JOINTS or model.joints[j].nq != 1 or model.joints[j].nv != 1:
            error = unsupported_joint_error(source, model.names[j], kind, names)
            error.robot = name
            raise error
    if model.nq != model.nv:
        raise fail(f"has nq = {model.nq} != nv = {model.nv}; every joint must have one coordinate")
    if not np.all(np.isfinite(model.gravity.linear)):
        raise fail(f"gravity {model.gravity.linear} is not finite; set model.gravity to a finite vector")
    for j in range(1, model.njoints):
        placement = model.jointPlacements[j]
        if not (np.all(np.isfinite(placement.translation)) and np.all(np.isfinite(placement.rotation))):
            raise fail(f"joint '{model.names[j]}' has a non-finite placement; fix its <origin>; joints are {names}",
                       joint=model.names[j])
        if "Unaligned" in model.joints[j].shortname():
            axis = np.asarray(model.joints[j].extract().axis if hasattr(model.joints[j], "extract") else [1, 0, 0])
            if not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-12:
                raise fail(f"joint '{model.names[j]}' has a zero or non-finite axis {axis}; give a unit axis; "
                           f"joints are {names}", joint=model.names[j], value=axis.tolist())
    for frame in model.frames:
        if not (np.all(np.isfinite(frame.placement.translation)) and np.all(np.isfinite(frame.placement.rotation))):
            raise fail(f"frame '{frame.name}' has a non-finite placement; fix its <origin>", joint=frame.name)
    links = body_links(model)
    subtree_mass = np.zeros(model.njoints)
    for j in range(1, model.njoints):
        body, link = model.inertias[j], links[j]
        mass = float(body.mass)
        if not math.isfinite(mass) or mass < 0:
            raise fail(f"the body of joint '{model.names[j]}' (link '{link}') has mass {mass:g} kg; masses are finite "
                       f"and >= 0; joints are {names}", joint=model.names[j], value=mass, link=link)
        if not np.all(np.isfinite(body.lever)):
            raise fail(f"the body of joint '{model.names[j]}' (link '{link}') has a non-finite centre of mass "
                       f"{body.lever}; joints are {names}", joint=model.names[j], link=link)
        problem = inertia_problem(body.inertia)
        if problem:
            raise fail(f"the body of joint '{model.names[j]}' (link '{link}'): its rotational inertia {problem}; "
                       f"joints are {names}", joint=model.names[j], value=np.asarray(body.inertia).tolist(), link=link)
        subtree_mass[j] = mass
    for j in range(model.njoints - 1, 0, -1):  # parents come before children in Pinocchio's order
        subtree_mass[model.parents[j]] += subtree_mass[j]
    armature = np.asarray(model.armature, dtype=float)
    if armature.shape == (model.nv,) and (not np.all(np.isfinite(armature)) or np.any(armature < 0)):
        raise fail(f"armature {armature} has negative or non-finite entries; joints are {names}",
                   value=armature.tolist())
    lower, upper, effort = model.lowerPositionLimit, model.upperPositionLimit, model.effortLimit
    for j in range(1, model.njoints):
        i, joint = model.joints[j].idx_q, model.names[j]
        if np.isnan(lower[i]) or np.isnan(upper[i]) or lower[i] > upper[i]:
            raise fail(f"joint '{joint}' has limits [{lower[i]:g}, {upper[i]:g}]: lower must be <= upper (and not "
                       f"NaN); joints are {names}", joint=joint, value=(float(lower[i]), float(upper[i])))
        v = model.joints[j].idx_v
        if np.isnan(effort[v]) or effort[v] < 0:
            raise fail(f"joint '{joint}' has effort limit {effort[v]:g}; efforts are >= 0 [N m or N]; joints are "
                       f"{names}", joint=joint, value=float(effort[v]))
        if subtree_mass[j] <= 0 and armature[v] <= 0:
            link = links[j]
            raise fail(f"joint '{joint}' moves no mass (link '{link}' and everything after it are massless), so M "
                       f"is singular; give '{link}' an <inertial> with mass > 0, or lock the joint "
                       f"(locked_joints=['{joint}']); joints are {names}", joint=joint, link=link)
    check_data_size(model.nv, source, name=name)
    _check_mass_matrix(model, source, name, names)


def _check_mass_matrix(model: pin.Model, source: str, name: str | None, names: list[str]) -> None:
    """Refuse a model whose M is singular at two generic configurations (a singularity that
    holds at generic configurations holds everywhere: det M(q) is analytic in q)."""
    data = model.createData()
    worst = None
    for q in generic_configurations(model):
        M = mass_matrix(model, data, q)
        if not np.all(np.isfinite(M)):
            raise ModelError(f"{source}: the joint-space inertia matrix M has non-finite entries at q = {q}; check "
                             "the masses, inertias and origins", robot=name)
        moments = np.linalg.eigvalsh(M)
        if moments[0] > SINGULAR_M_RTOL * max(moments[-1], 1e-300):
            return
        worst = M
    assert worst is not None
    moments, vectors = np.linalg.eigh(worst)  # the joint named: the largest entry of M's null direction
    j = int(np.argmax(np.abs(vectors[:, 0])))
    joint = names[j]
    raise ModelError(
        f"{source}: the joint-space inertia matrix M is singular (eigenvalues {np.array2string(moments, precision=3)}) "
        f"at generic configurations: joint '{joint}' moves no inertia about its axis (e.g. a point mass on the axis, "
        f"or massless links). Give the links it moves a rotational inertia, or lock it (locked_joints=['{joint}']); "
        f"joints are {names}", robot=name, joint=joint, value=moments.tolist())


def rigid_transform_problem(matrix: np.ndarray, tolerance: float = 1e-9) -> str | None:
    """Why a 4x4 matrix is not a rigid transform (rotation + translation), or None.

    For `Robot`'s base placement: a scaled or sheared "rotation" would scale X.

    Args:
        matrix: The 4x4 homogeneous matrix.
        tolerance: Allowed deviation of R^T R from I and of det R from 1.

    Returns:
        A phrase for a message, or None when it is rigid.
    """
    matrix = np.asarray(matrix, dtype=float)
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        return "is not a finite 4x4 matrix"
    if np.abs(matrix[3] - [0, 0, 0, 1]).max() > tolerance:
        return f"has last row {matrix[3]}, not [0, 0, 0, 1]"
    rotation = matrix[:3, :3]
    if np.abs(rotation.T @ rotation - np.eye(3)).max() > tolerance or np.linalg.det(rotation) < 0:
        return ("has a 3x3 block that is not a rotation (R^T R != I or det R < 0: it scales, shears or mirrors); "
                "give a rotation matrix, or use {'xyz': [...], 'rpy': [...]}")
    return None


def check_task_frames(task_frame: Any, robot: str) -> None:
    """A list of task frames names each frame once: a frame listed twice repeats rows of J, so
    J J^T would be singular (other problems of the names are the `TaskMap`'s to report).

    Raises:
        TaskFrameError: A frame is listed twice (the error's value is that frame).
    """
    if not isinstance(task_frame, (list, tuple)) or not all(isinstance(f, str) and f for f in task_frame):
        return
    try:
        unique_names(list(task_frame), "task_frame", what="task frame")
    except ConfigurationError as exc:
        repeated = next(f for i, f in enumerate(task_frame) if f in task_frame[:i])
        raise TaskFrameError(f"robot '{robot}': task_frame: {problem_of(exc)} (a frame listed twice repeats rows of "
                             "J, so J J^T is singular)", robot=robot, key="task_frame", value=repeated) from exc
