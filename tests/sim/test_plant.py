"""Plants: Pinocchio ABA inverts eq. (1) (analytic model), conserves energy, adds friction;
perturbed models (mass, length, joint offset) against direct constructions; and the two protocols:
a new ODE plant or stepped plant is one class that `simulate` runs (against the Pinocchio plant)."""

import numpy as np
import pinocchio as pin
import pytest
from helpers import paper_controller
from planar_model import PlanarChain

from robot_containment.control.references import Constant, Harmonic
from robot_containment.errors import ConfigurationError, DivergenceError
from robot_containment.model.paper_arms import PAPER_ARMS
from robot_containment.model.robot import paper_robot
from robot_containment.sim.kinds import PLANT_KINDS, make_plant, plant_class
from robot_containment.sim.loop import simulate
from robot_containment.sim.perturbation import perturbed_model
from robot_containment.sim.plant import COULOMB_VELOCITY, OdePlant, PinocchioPlant, SteppedPlant
from robot_containment.team.graph import Leader, Team

ARMS = {s.name: s for s in PAPER_ARMS}


def analytic(name):
    s = ARMS[name]
    return PlanarChain(s.link_lengths, s.link_masses, vertical=s.plane == "vertical")


def test_free_arm_conserves_energy():
    """Unforced, undamped, gravity on: total energy constant under RK4 with dt = 0.1 ms for 1 s."""
    robot = paper_robot("sim_leader_2")
    plant = PinocchioPlant.from_robot(robot)
    q, qd = np.array([0.4, -0.3, 0.8]), np.zeros(3)
    zero = np.zeros(3)

    def energy(q, qd):
        robot.update(q, qd)
        return 0.5 * qd @ robot.M @ qd + pin.computePotentialEnergy(robot.model, robot.model.createData(), q)

    def f(x):
        return np.concatenate([x[3:], plant.forward_dynamics(x[:3], x[3:], zero)])

    x, dt = np.concatenate([q, qd]), 1e-4
    E0 = energy(q, qd)
    for _ in range(10000):
        k1 = f(x); k2 = f(x + dt / 2 * k1); k3 = f(x + dt / 2 * k2); k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.abs(x[3:]).max() > 1.0  # the arm really fell
    assert abs(energy(x[:3], x[3:]) - E0) < 1e-8 * max(1.0, abs(E0))


def test_forward_dynamics_inverts_equation_1(rng):
    robot = paper_robot("sim_leader_3")
    model = analytic("sim_leader_3")
    q, qd, tau = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    qdd = PinocchioPlant.from_robot(robot).forward_dynamics(q, qd, tau)
    np.testing.assert_allclose(model.M(q) @ qdd + model.C(q, qd) @ qd + model.G(q), tau, atol=1e-10)




def test_friction_is_viscous_plus_smooth_coulomb(rng):
    robot = paper_robot("sim_leader_3")
    plant = PinocchioPlant.from_robot(robot, viscous_friction=[0.1, 0.2, 0.3], coulomb_friction=0.05)
    frictionless = PinocchioPlant.from_robot(robot)
    q, qd, tau = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    expected = tau - np.array([0.1, 0.2, 0.3]) * qd - 0.05 * np.tanh(qd / COULOMB_VELOCITY)
    np.testing.assert_allclose(plant.forward_dynamics(q, qd, tau), frictionless.forward_dynamics(q, qd, expected),
                               atol=1e-12)
    with pytest.raises(ConfigurationError, match=r"plant 'sim_leader_3': viscous_friction: must be >= 0, got -1\.0"):
        PinocchioPlant.from_robot(robot, viscous_friction=-1.0)


def test_perturbed_masses_and_lengths_match_the_analytic_model(rng):
    """Scaling link masses and lengths of the plant equals the analytic chain with those values."""
    robot = paper_robot("sim_leader_1")
    spec = ARMS["sim_leader_1"]
    masses, lengths = np.array([1.2, 0.8, 1.1]), np.array([1.0, 1.1, 0.9])
    plant = PinocchioPlant(perturbed_model(robot.model, mass_scale=masses, length_scale=lengths))
    chain = PlanarChain(np.array(spec.link_lengths) * lengths, np.array(spec.link_masses) * masses, vertical=True)
    q, qd, tau = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    qdd = plant.forward_dynamics(q, qd, tau)
    np.testing.assert_allclose(chain.M(q) @ qdd + chain.C(q, qd) @ qd + chain.G(q), tau, atol=1e-9)


def test_joint_offset_shifts_the_joint_zero(rng):
    robot = paper_robot("sim_leader_2")
    offset = np.array([0.1, -0.05, 0.2])
    model = perturbed_model(robot.model, joint_offset=offset)
    q = rng.normal(size=3)
    a, b = robot.model.createData(), model.createData()
    pin.framesForwardKinematics(robot.model, a, q + offset)
    pin.framesForwardKinematics(model, b, q)
    fid = robot.model.getFrameId("tip")
    np.testing.assert_allclose(b.oMf[fid].translation, a.oMf[fid].translation, atol=1e-12)
    with pytest.raises(ConfigurationError, match=r"^mass_scale: 2 entries for the 3 moving links; give a scalar or 3 entries$"):
        perturbed_model(robot.model, mass_scale=[1.0, 2.0])
    with pytest.raises(ConfigurationError, match=r"^mass_scale: 1000000.0: a scale of the URDF's value must be within "
                                                 r"\[0.001, 1000\]$"):
        perturbed_model(robot.model, mass_scale=1e6)


# ----------------------------------------------------------------- the protocols
class AnalyticPlant(OdePlant):
    """A new ODE plant in one class: the analytic chain's forward dynamics M^-1 (tau - C qd - G)."""

    kind = "analytic"

    def __init__(self, name):
        self.name, self.chain = name, analytic(name)
        self.viscous, self.coulomb = np.zeros(3), np.zeros(3)
        self.tau, self.ddq = np.zeros(3), np.zeros(3)
        self.calls = 0

    @property
    def dof(self):
        return 3

    @classmethod
    def for_robot(cls, robot, dt, **options):
        return cls(robot.name)

    def _write(self, q, qd):
        self.calls += 1
        c = self.chain
        self.ddq[:] = np.linalg.solve(c.M(q), self.tau - c.C(q, qd) @ qd - c.G(q))

    def dynamics(self, q, qd):
        return self._write, (q, qd)


class RungeKuttaPlant(SteppedPlant):
    """A new stepped plant in one class: Pinocchio's ABA integrated by its own RK4 in n sub-steps."""

    kind = "rk4-substeps"

    def __init__(self, robot, substeps=1, fail_at=None):
        self.name, self.model = robot.name, robot.model
        self.data = robot.model.createData()
        self.viscous = self.coulomb = np.zeros(robot.dof)
        self.substeps, self.fail_at, self.steps, self.finished = substeps, fail_at, 0, 0
        self.x, self.u = np.zeros(2 * robot.dof), np.zeros(robot.dof)

    @property
    def dof(self):
        return self.model.nv

    @classmethod
    def for_robot(cls, robot, dt, **options):
        return cls(robot, **options)

    def reset(self, q, qd=None):
        self.x[:] = np.concatenate([q, np.zeros(self.dof) if qd is None else qd])

    def read(self):
        return self.x[: self.dof].copy(), self.x[self.dof :].copy()

    def set_torque(self, tau):
        self.u[:] = tau

    def advance(self, dt):
        self.steps += 1
        if self.steps == self.fail_at:
            raise DivergenceError(f"plant '{self.name}' failed", robot=self.name)
        n, h = self.dof, dt / self.substeps

        def f(x):
            return np.concatenate([x[n:], pin.aba(self.model, self.data, x[:n], x[n:], self.u)])

        for _ in range(self.substeps):
            k1 = f(self.x)
            k2 = f(self.x + h / 2 * k1)
            k3 = f(self.x + h / 2 * k2)
            k4 = f(self.x + h * k3)
            self.x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def finish(self):
        self.finished += 1


def one_leader():
    controller = paper_controller(paper_robot("sim_leader_2"), torque_limit=20.0)
    return Team([Leader("sim_leader_2", controller, np.array([0.4, -0.3, 0.8]),
                        reference=Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1]))])


@pytest.mark.slow
def test_a_new_ode_plant_is_one_class_integrated_like_pinocchio_s():
    plant = AnalyticPlant("sim_leader_2")
    ours = simulate(one_leader(), 1.0, 1e-3, plants={"sim_leader_2": plant})
    reference = simulate(one_leader(), 1.0, 1e-3)
    assert plant.calls == 4 * 1000 + 1  # every RK4 stage of every step, and the last log
    np.testing.assert_allclose(ours.robots[0].q, reference.robots[0].q, rtol=0, atol=1e-9)
    assert np.abs(reference.robots[0].q[-1] - reference.robots[0].q[0]).max() > 0.1  # a real motion
    assert ours.integrator == "rk4" and not ours.balance_exact  # not known to match the model


def test_a_new_stepped_plant_is_one_class_run_under_sample_and_hold():
    """Its own RK4 with the held torque is the ODE plant's sample-and-hold run at the same step."""
    robot = one_leader().members[0].robot
    plant = RungeKuttaPlant(robot)
    ours = simulate(one_leader(), 1.0, 1e-3, control_period=2e-3, plants={"sim_leader_2": plant})
    reference = simulate(one_leader(), 1.0, 1e-3, control_period=2e-3)
    np.testing.assert_allclose(ours.robots[0].q, reference.robots[0].q, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(ours.robots[0].tau_applied[:-1:2], ours.robots[0].tau_applied[1::2])  # held
    assert ours.integrator == "rk4-substeps" and plant.finished == 1
    with pytest.raises(ConfigurationError, match=r"plant 'rk4-substeps' advances itself with the held torque, so it "
                                                 r"needs sample-and-hold control"):
        simulate(one_leader(), 1.0, 1e-3, plants={"sim_leader_2": RungeKuttaPlant(robot)})


def test_a_stepped_plant_is_finished_when_the_run_fails():
    robot = one_leader().members[0].robot
    plant = RungeKuttaPlant(robot, fail_at=5)
    with pytest.raises(DivergenceError, match="failed"):
        simulate(one_leader(), 1.0, 1e-3, control_period=1e-3, plants={"sim_leader_2": plant})
    assert plant.finished == 1 and plant.steps == 5


def test_plants_must_fit_the_team():
    team = Team([Leader("A", paper_controller(paper_robot("sim_leader_1")), np.zeros(3), reference=Constant([0.5, 0.5])),
                 Leader("B", paper_controller(paper_robot("sim_leader_1")), np.zeros(3), reference=Constant([0.5, 0.4]))])
    shared = PinocchioPlant.from_robot(paper_robot("sim_leader_1"))
    cases = [
        ({"C": shared}, r"plants are given for \['C'\], which are not robots of the team \['A', 'B'\]"),
        ({"A": "pinocchio"}, r"robot 'A': its plant must be a Plant \(an OdePlant or a SteppedPlant\), got str"),
        ({"A": PinocchioPlant.from_robot(paper_robot("exp_follower"))}, r"robot 'A': the plant has 4 joints, its "
                                                                        r"controller's model 3"),
        ({"A": shared, "B": shared}, r"robots 'A' and 'B' share one plant object"),
        ({"A": RungeKuttaPlant(paper_robot("sim_leader_1"))}, r"mix ODE plants and stepped plants"),
    ]
    for plants, message in cases:
        with pytest.raises(ConfigurationError, match=message):
            simulate(team, 0.01, 1e-3, control_period=1e-3, plants=plants)
    with pytest.raises(ConfigurationError, match=r"plant = 'bullet' is unknown; use one of \['pinocchio', 'mujoco'\]"):
        simulate(team, 0.01, 1e-3, plant="bullet")


def test_plant_kinds_are_built_by_name_at_one_place():
    robot = paper_robot("sim_leader_1")
    plant = make_plant("pinocchio", robot, 1e-3, viscous_friction=0.2)
    assert isinstance(plant, PinocchioPlant) and plant.name == robot.name
    np.testing.assert_array_equal(plant.viscous, [0.2, 0.2, 0.2])
    assert set(PLANT_KINDS) == {"pinocchio", "mujoco"} and plant_class("mujoco").kind == "mujoco"
