"""The typed, checked form of a scenario: frozen spec dataclasses whose fields are the file's keys.

`schema.py` turns a TOML table into a `ScenarioSpec` (its robots are `RobotSpec`s, their tables
the small specs below and those of `task_specs.py`), checking every value once with the
package's own rules; `building.py` constructs the package's objects from the specs. Specs hold
plain values (numbers, tuples, strings), so they pickle (a study's workers rebuild from them).
Each key field carries its documentation (`keys.documented`), from which `schema.scenario_keys` lists
the format for a reference page.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.adaptation import Adaptation
from ..control.adaptation.config import FRICTION, TERMS
from ..control.nonlinearity import Atan, atan_scale
from ..control.policies import JointLimitGuard, SingularityPolicy
from ..realtime.franka.library import REALTIME, ipv4
from ..realtime.franka.loop import LATE_AFTER, check_late_after
from ..realtime.franka.model import FLANGE
from ..sim.kinds import PLANT_KINDS, all_integrator_names
from ..team.graph import robot_name
from ..team.rules import ACCELERATIONS, acceleration_cutoff
from ..viz import options as viewer_options
from .context import join
from .keys import (
    BOOLEAN,
    INTEGER,
    NAME,
    NAMES,
    STRING,
    Value,
    choice,
    documented,
    key_fields,
    number,
    per_entry,
    rule,
    vector,
)
from .task_specs import ReferenceSpec, SubTaskSpec, WeightsSpec


def checked_by(kind: str) -> Value:
    """A value that its table's constructor checks as a whole (kept as written until then)."""
    return Value(kind, lambda ctx, value, where: value)


# ------------------------------------------------------------------ a robot's small tables
@dataclass(frozen=True, kw_only=True)
class PlacementSpec:
    """Where a robot's base sits in the world."""

    xyz: tuple[float, ...] = documented("the base's position", vector(3), default=(0.0, 0.0, 0.0), units="m")
    rpy: tuple[float, ...] = documented("the base's roll, pitch, yaw", vector(3, angles=True), default=(0.0, 0.0, 0.0),
                                        units="rad")

    def build(self) -> dict[str, list[float]]:
        """`Robot.load`'s base_placement."""
        return {"xyz": list(self.xyz), "rpy": list(self.rpy)}


@dataclass(frozen=True, kw_only=True)
class NonlinearitySpec:
    """The saturating function P of Section IV; a file gives P(e) = b atan(e)."""

    type: str = documented("the function's type (CustomNonlinearity is for Python)", checked_by('"atan"'), default="atan")
    b: float = documented("the scale b of P(e) = b atan(e), in (0, 1]", rule("number in (0, 1]", atan_scale), default=1.0)

    def build(self) -> Atan:
        return Atan(self.b)


@dataclass(frozen=True, kw_only=True)
class SingularitySpec:
    """Damped least squares near singular J J^T (`SingularityPolicy`)."""

    threshold: float = documented("the manipulability below which J J^T is damped", checked_by("number > 0"),
                                  default=SingularityPolicy.threshold, units="m^eps")
    max_damping: float = documented("mu at a singularity (0: refuse instead of damping)", checked_by("number >= 0"),
                                    default=SingularityPolicy.max_damping, units="m")

    def build(self) -> SingularityPolicy:
        return SingularityPolicy(self.threshold, self.max_damping)


@dataclass(frozen=True, kw_only=True)
class GuardSpec:
    """The joint-limit guard (`JointLimitGuard`)."""

    margin: float = documented("the guard's boundary: this fraction of each joint's range inside the limit (< 0.5)",
                               checked_by("number > 0"), default=JointLimitGuard.margin)
    max_margin: float = documented("the largest distance of the boundary from the limit", checked_by("number > 0"),
                                   default=JointLimitGuard.max_margin, units="rad or m")
    gain: float = documented("Phi_j = Lambda_j = gain * Sigma_j of the limit rows", checked_by("number > 0"),
                             default=JointLimitGuard.gain)

    def build(self) -> JointLimitGuard:
        return JointLimitGuard(self.margin, self.max_margin, self.gain)


@dataclass(frozen=True, kw_only=True)
class PlantSpec:
    """The robot's simulated plant, when it differs from the controller's model (Remark 1)."""

    mass_scale: float | tuple[float, ...] | None = documented(
        "each moving link's mass and inertia times this (within [0.001, 1000])", checked_by("number or list (one per "
                                                                                          "moving link)"), default=None)
    inertia_scale: float | tuple[float, ...] | None = documented(
        "each link's rotational inertia times this besides", checked_by("number or list (one per moving link)"),
        default=None)
    length_scale: float | tuple[float, ...] | None = documented(
        "each link's geometry times this", checked_by("number or list (one per moving link)"), default=None)
    joint_offset: float | tuple[float, ...] | None = documented(
        "each joint's zero displaced by this", per_entry("moving link", angles=True), default=None, units="rad or m")
    viscous_friction: float | tuple[float, ...] | None = documented(
        "b of the friction torque -b qd", per_entry("joint", non_negative=True), default=None, units="N m s/rad")
    coulomb_friction: float | tuple[float, ...] | None = documented(
        "c of the friction torque -c tanh(qd / 0.01 rad/s)", per_entry("joint", non_negative=True), default=None,
        units="N m")

    def perturbations(self) -> dict[str, Any]:
        """The keyword arguments of `perturbed_model` that are given."""
        return {k: v for k in ("mass_scale", "inertia_scale", "length_scale", "joint_offset")
                if (v := getattr(self, k)) is not None}

    def friction(self) -> dict[str, Any]:
        """The plant's friction options that are given."""
        return {k: v for k in ("viscous_friction", "coulomb_friction") if (v := getattr(self, k)) is not None}


@dataclass(frozen=True, kw_only=True)
class ShapingSpec:
    """Command shaping after the law (rate limit first), within the controller's bound B."""

    rate_limit: float | tuple[float, ...] | None = documented(
        "the largest torque rate (TorqueRateLimiter's max_rate)", per_entry("joint", positive=True), default=None,
        units="N m/s")
    cutoff_hz: float | tuple[float, ...] | None = documented(
        "a first-order low-pass filter's cutoff (LowPassFilter)", per_entry("joint", positive=True), default=None,
        units="Hz")


ADAPTATION = Adaptation()  # the adaptation keys' defaults are `Adaptation`'s own


@dataclass(frozen=True, kw_only=True)
class AdaptationSpec:
    """The adaptive law (`control/adaptation`): `adaptation = true` for the defaults, or a table."""

    gamma: float = documented("scale of the default adaptation gain Gamma", number(positive=True),
                              default=ADAPTATION.gamma)
    bandwidth: float = documented("the tracking term's bandwidth, in units of the velocity loop's rate",
                                  number(positive=True), default=ADAPTATION.bandwidth)
    friction: str = documented("the joint friction estimated", choice(FRICTION), default=ADAPTATION.friction)
    rotor_inertia: bool = documented("estimate a rotor inertia per joint", BOOLEAN, default=ADAPTATION.rotor_inertia)
    terms: str = documented("\"full\" (every inertial parameter) or \"gravity\" (masses and first moments)",
                            choice(TERMS), default=ADAPTATION.terms)
    mass_range: tuple[float, float] = documented("each body's mass within these factors of the URDF's",
                                                 Value("list of 2 numbers, 0 < low <= 1 <= high",
                                                       lambda ctx, v, k: ctx.vector(v, k, 2)),
                                                 default=ADAPTATION.mass_range)
    payload: float | None = documented("extra mass allowed on the bodies carrying the task frames",
                                       number(non_negative=True), default=ADAPTATION.payload, units="kg",
                                       default_doc="half the arm's moving mass")
    radius_factor: float = documented("each body's bounding sphere, times its size", number(positive=True),
                                      default=ADAPTATION.radius_factor)
    identification: bool = documented("add the energy-balance identification (composite adaptation)", BOOLEAN,
                                      default=ADAPTATION.identification)
    energy_noise: float | None = documented("the expected error of the measured energy balance", number(positive=True),
                                            default=ADAPTATION.energy_noise, units="J",
                                            default_doc="1e-4 of the arm's m g reach")
    forgetting: float = documented("rate at which the least-squares gain returns to Gamma", number(non_negative=True),
                                   default=ADAPTATION.forgetting, units="1/s")
    coulomb_velocity: float = documented("v_c of the smooth Coulomb term", number(positive=True),
                                         default=ADAPTATION.coulomb_velocity, units="rad/s")
    viscous_max: float | None = documented("upper bound of every viscous coefficient", number(positive=True),
                                           default=ADAPTATION.viscous_max, units="N m s/rad",
                                           default_doc="0.1 B s/rad")
    coulomb_max: float | None = documented("upper bound of every Coulomb coefficient", number(positive=True),
                                           default=ADAPTATION.coulomb_max, units="N m",
                                           default_doc="0.1 B")
    rotor_inertia_max: float | None = documented("upper bound of every rotor inertia", number(positive=True),
                                                 default=ADAPTATION.rotor_inertia_max, units="kg m^2",
                                                 default_doc="10 M_ii(q_ref)")

    def build(self) -> Adaptation:
        """The `Adaptation` (its own rules check the values together)."""
        return Adaptation(**{f.name: getattr(self, f.name) for f in key_fields(AdaptationSpec)})


# ------------------------------------------------------------------ a robot
@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """A robot table of the scenario, merged with `[defaults]` and checked.

    Attributes:
        key: Where it is in the file ("leaders[0]", "followers[1]", "follower").
        role: "leader" or "follower".
        inherited: The keys that come from `[defaults]` (named `defaults.<key>` in messages).
        (and the robot keys, documented by their fields)
    """

    key: str
    role: str
    inherited: frozenset[str] = frozenset()
    name: str = documented("the robot's name (it names result files and arrays)", rule(NAME.type, robot_name))
    urdf: str | None = documented("the URDF file: as given, next to the scenario, or a shipped one", STRING, default=None,
                                  default_doc="give urdf or example_robot_data")
    example_robot_data: str | None = documented("a robot of example_robot_data, e.g. \"panda\"", STRING, default=None,
                                                default_doc="give urdf or example_robot_data")
    task_frame: tuple[str, ...] = documented("the task frame, or a list of them", checked_by("frame name or list of them"))
    task_axes: str = documented("the world axes of the task frames' positions, e.g. \"xz\"", checked_by("string of x, y, z"))
    base_placement: PlacementSpec | None = documented("where the base sits", checked_by("table { xyz, rpy }"), default=None,
                                                      default_doc="the URDF's world frame")
    joints: tuple[str, ...] | None = documented("the joints to control; every other one is locked", NAMES, default=None,
                                                default_doc="every joint")
    locked_joints: tuple[str, ...] = documented("joints to lock (instead of joints)", NAMES, default=())
    locked_configuration: tuple[tuple[str, float], ...] = documented(
        "the locked joints' positions, { joint = value }", checked_by("table of angles"), default=(),
        units="rad or m", default_doc="the neutral configuration")
    package_dirs: tuple[str, ...] = documented("folders in which package:// meshes resolve", checked_by("list of folders"),
                                               default=())
    load_geometry: bool = documented("load the visual meshes (only a viewer needs them; a run without one loads none)",
                                     BOOLEAN, default=True)
    q0: tuple[float, ...] = documented("the initial joint positions, inside the joint limits", vector(angles=True),
                                       units="rad or m")
    qd0: tuple[float, ...] | None = documented("the initial joint velocities", vector(), default=None, units="rad/s",
                                               default_doc="zero")
    torque_limit: float | tuple[float, ...] | None = documented(
        "the bound B of the applied torque (2)", per_entry("joint", positive=True), default=None, units="N m",
        default_doc="the URDF's effort limits")
    phi: float | tuple[float, ...] | None = documented("the gain Phi of (8) (phi_gain)", checked_by("number > 0 or list of "
                                                                                            "one per task axis"),
                                                       default=None, units="N", default_doc="Gains.for_robot")
    lam: float | tuple[float, ...] | None = documented("the gain Lambda of (8)", checked_by("number > 0 or list of one per "
                                                                                   "task axis"),
                                                       default=None, units="N s/m", default_doc="Gains.for_robot")
    sigma: float | tuple[float, ...] | None = documented("the gain Sigma of (8)", per_entry("joint", positive=True),
                                                         default=None, units="N m s/rad", default_doc="Gains.for_robot")
    nonlinearity: NonlinearitySpec | None = documented("P of Section IV", checked_by("table { type, b }"), default=None,
                                                       default_doc="atan with b = 1")
    subtask: SubTaskSpec | tuple[SubTaskSpec, ...] | None = documented(
        "the null-space sub-task (Section VI), or a list of them with weights", checked_by("table or list of tables"),
        default=None, default_doc="hold the start posture")
    singularity: SingularitySpec | None = documented("the damping near singular J J^T", checked_by("table"), default=None,
                                                     default_doc="the controller's default policy")
    limit_guard: bool | GuardSpec | None = documented("the joint-limit guard: true, false or its table",
                                                      checked_by("true, false or table"), default=None,
                                                      default_doc="on for joints with finite limits")
    plant: PlantSpec | None = documented("the simulated plant's perturbation and friction", checked_by("table"), default=None,
                                         default_doc="the controller's model")
    shaping: ShapingSpec | None = documented("command shaping (needs control_period)", checked_by("table"), default=None,
                                             default_doc="none")
    adaptation: AdaptationSpec | None = documented("the adaptive law: true (the defaults), false, or its table",
                                                   checked_by("true, false or table"), default=None,
                                                   default_doc="none (the URDF's model)")
    address: str | None = documented("the robot's IPv4 address (plant = \"franka\")", rule("IPv4 address", ipv4),
                                      default=None, default_doc="required with plant = \"franka\"")
    realtime: str = documented("libfranka's scheduling (plant = \"franka\"): \"enforce\" on a real robot (a PREEMPT_RT "
                               "kernel), \"ignore\" for a simulated one", choice(REALTIME), default="ignore")
    flange: str = documented("the URDF link of libfranka's flange frame F (plant = \"franka\")", STRING, default=FLANGE)
    model_load: bool = documented("add the end-effector load the robot reports (its hand) to the model (plant = "
                                  "\"franka\")", BOOLEAN, default=False)
    armature: float | tuple[float, ...] | None = documented(
        "the rotor inertia added to the model per joint (plant = \"franka\")", per_entry("joint", non_negative=True),
        default=None, units="kg m^2", default_doc="the URDF's (none)")
    reference: ReferenceSpec | None = documented("a leader's desired path X_d(t)", checked_by("table with a type"),
                                                 default=None, default_doc="required for a leader")
    neighbours: tuple[str, ...] | None = documented(
        "a follower's neighbours: { name = weight, ... } or a list of names with weights",
        checked_by("table or list of robot names"), default=None, default_doc="[follower]: the leaders in order")
    weights: WeightsSpec | None = documented("a follower's convex weights over its neighbours, or a blend table",
                                             checked_by("list of numbers >= 0 summing to 1, or table"), default=None)

    @property
    def task_dim(self) -> int:
        """The task's dimension: task axes per task frame."""
        return len(self.task_frame) * len(self.task_axes)

    def where(self, name: str) -> str:
        """The dotted path of the robot key `name` in the file (`defaults.<name>` when inherited)."""
        return join("defaults", name) if name in self.inherited else join(self.key, name)

    def locked_positions(self) -> dict[str, float]:
        """The locked joints' positions by name [rad or m]."""
        return dict(self.locked_configuration)


FRANKA = "franka"
"""The plant of a scenario whose robots are Frankas at their addresses, driven over libfranka."""
FRANKA_KEYS = {"address", "realtime", "flange", "model_load", "armature"}
FRANKA_TOP_KEYS = {"late_after"}
MODEL_KEYS = {"name", "urdf", "example_robot_data", "task_frame", "task_axes", "base_placement", "joints",
              "locked_joints", "locked_configuration", "package_dirs", "load_geometry", "q0", "qd0"} | FRANKA_KEYS
CONTROL_KEYS = {"torque_limit", "phi", "lam", "sigma", "nonlinearity", "subtask", "singularity", "limit_guard", "plant",
                "shaping", "adaptation"}
DEFAULTS_KEYS = CONTROL_KEYS | {"load_geometry"} | (FRANKA_KEYS - {"address"})
LEADER_KEYS = MODEL_KEYS | CONTROL_KEYS | {"reference"}
FOLLOWER_KEYS = MODEL_KEYS | CONTROL_KEYS | {"neighbours", "weights"}


# ------------------------------------------------------------------ the top level
@dataclass(frozen=True, kw_only=True)
class NoiseSpec:
    """Gaussian noise on the states the controllers read at control instants (`sim/options.py`)."""

    q: float = documented("the standard deviation on the joint positions", number(non_negative=True), default=0.0,
                          units="rad")
    qd: float = documented("the standard deviation on the joint velocities", number(non_negative=True), default=0.0,
                           units="rad/s")
    seed: float = documented("the random generator's seed", INTEGER, default=0.0, default_doc="0")

    def options(self) -> dict[str, float]:
        """`simulate`'s sensor_noise."""
        return {"q": self.q, "qd": self.qd, "seed": self.seed}


@dataclass(frozen=True, kw_only=True)
class CameraSpec:
    """What the viewer's camera fixes (`viz.options.CameraSettings`); the rest is framed."""

    target: tuple[float, ...] | None = documented("the point looked at", checked_by("list of 3 numbers"), default=None,
                                                  units="m", default_doc="the centre of the focused region")
    distance: float | None = documented("from the target to the eye", checked_by("number > 0"), default=None, units="m",
                                        default_doc="framed to fill")
    direction: tuple[float, ...] | None = documented("from the target towards the eye (world z up)",
                                                     checked_by("list of 3 numbers"), default=None,
                                                     default_doc="the task plane's normal")
    fill: float | None = documented("the fraction of the view the focused region spans, in (0, 1]", checked_by("number"),
                                    default=None, default_doc="0.7 for the task, 0.85 for the robots")

    def build(self) -> viewer_options.CameraSettings:
        return viewer_options.CameraSettings(
            target=None if self.target is None else np.array(self.target), distance=self.distance,
            direction=None if self.direction is None else (self.direction[0], self.direction[1], self.direction[2]),
            fill=self.fill)


@dataclass(frozen=True, kw_only=True)
class ViewerSpec:
    """`ContainmentViewer`'s options (viz/options.py)."""

    side_by_side: float | None = documented("robot k drawn at y = k * side_by_side", checked_by("number >= 0"),
                                            default=None, units="m", default_doc="0 (where they are)")
    focus: str | None = documented("what the camera frames", choice(viewer_options.FOCUS), default=None,
                                   default_doc='"task"')
    locked_bodies: str | None = documented("how links carried only by locked joints are drawn",
                                           choice(viewer_options.LOCKED_BODIES), default=None, default_doc='"carriers"')
    camera: CameraSpec | None = documented("the camera", checked_by("table { target, distance, direction, fill }"),
                                           default=None, default_doc="framed on the focus")

    def options(self) -> dict[str, Any]:
        """The keyword arguments of `ContainmentViewer` that the file gives."""
        given = {k: getattr(self, k) for k in ("side_by_side", "focus", "locked_bodies") if getattr(self, k) is not None}
        if self.camera is not None:
            given["camera"] = self.camera.build()
        return given


#: An integrator's name; which names step the scenario's plant is checked with the plant (`schema.py`).
INTEGRATOR = Value("one of " + ", ".join(f'"{c}"' for c in all_integrator_names()),
                   lambda ctx, v, k: v if isinstance(v, str) else ctx.choice(v, k, all_integrator_names()))


@dataclass(frozen=True, kw_only=True)
class ScenarioSpec:
    """The checked scenario: its run options and its robots (leaders first)."""

    name: str = documented("the scenario's name (it names the default results folder)", NAME,
                           default_doc="the file's name without .toml")
    description: str = documented("a line about the scenario", STRING, default="")
    duration: float = documented("the run's length, a whole number of steps dt", checked_by("number > 0"), units="s")
    dt: float = documented("the integration step", checked_by("number > 0"), default=1e-3, units="s")
    integrator: str = documented("how the plants are stepped: the package's integrators (\"rk4\", \"heun\", \"euler\") "
                                 "a pinocchio plant, MuJoCo's (\"rk4\", \"euler\", \"implicit\", \"implicitfast\") "
                                 "a mujoco plant (`sim.kinds.integrator_options`)", INTEGRATOR, default="rk4")
    control_period: float | None = documented("sample-and-hold control at this period, a whole multiple of dt shorter "
                                              "than the run", checked_by("number > 0"), default=None, units="s",
                                              default_doc="continuous-time control")
    leader_acceleration: str = documented("how a neighbour's task acceleration is formed", choice(ACCELERATIONS),
                                          default="model")
    acceleration_cutoff: float = documented("the low-pass cutoff of \"estimated\" accelerations",
                                            rule("number > 0", acceleration_cutoff), default=20.0, units="Hz")
    sensor_noise: NoiseSpec | None = documented("noise on the measured states (needs control_period)",
                                                checked_by("table { q, qd, seed }"), default=None, default_doc="none")
    control_delay: int = documented("control periods between computing a torque and applying it (needs control_period)",
                                    checked_by("whole number >= 0"), default=0)
    plant: str = documented("the simulated plants, or \"franka\": every robot a Franka at its address, over libfranka",
                            choice((*PLANT_KINDS, FRANKA)), default="pinocchio")
    late_after: float = documented("robot time between two states after which a run on Frankas ends (this process "
                                   "was too slow); plant = \"franka\" only", rule("number > 0.001", check_late_after),
                                   default=LATE_AFTER,
                                   units="s")
    viewer: ViewerSpec = documented("the viewer's options", checked_by("table"), default=ViewerSpec(),
                                    default_doc="the viewer's defaults")
    robots: tuple[RobotSpec, ...] = ()

