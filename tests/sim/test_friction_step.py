"""A plant's friction as a damper the fixed step must integrate (`check_friction_step`): the
viscous term beyond the integrator's stability interval is refused before the run, the smooth
Coulomb term's slope at rest is warned about. Oracles: the methods' stability polynomials, the
generalized eigenvalues of (diag(b), M) from Pinocchio's CRBA, and runs just inside and just
outside the bound."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from helpers import paper_controller

from robot_containment.control.references import Harmonic
from robot_containment.errors import ConfigurationError, DiscreteTimeWarning, DivergenceError
from robot_containment.model.robot import paper_robot
from robot_containment.sim.integrators import INTEGRATORS
from robot_containment.sim.loop import simulate
from robot_containment.sim.plant import COULOMB_VELOCITY, PinocchioPlant
from robot_containment.team.graph import Leader, Team

Q0 = np.array([0.4, -0.3, 0.8])


def test_the_damping_limits_are_the_stability_polynomials_roots():
    """|R(-x)| = 1 at the end of the interval: RK4's 1 - x + x^2/2 - x^3/6 + x^4/24 comes back to
    +1 at the real root of x^3/24 - x^2/6 + x/2 - 1 (2.7853), Heun's 1 - x + x^2/2 at 2, explicit
    Euler's 1 - x reaches -1 at 2."""
    roots = np.roots([1 / 24, -1 / 6, 1 / 2, -1])
    rk4 = min(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0)
    assert INTEGRATORS["rk4"]().damping_limit == pytest.approx(rk4, abs=1e-8)
    assert INTEGRATORS["heun"]().damping_limit == pytest.approx(2.0, abs=1e-8)
    assert INTEGRATORS["euler"]().damping_limit == pytest.approx(2.0, abs=1e-8)


def test_the_damping_rates_are_the_generalized_eigenvalues_of_friction_and_mass():
    robot = paper_robot("sim_leader_2")
    b, c = np.array([0.3, 0.1, 0.02]), np.array([0.0, 0.05, 0.01])
    plant = PinocchioPlant(robot.model, name="p", viscous_friction=b, coulomb_friction=c)
    M = pin.crba(robot.model, robot.model.createData(), Q0)
    M = np.triu(M) + np.triu(M, 1).T
    (viscous, _), (smooth, joint) = plant.damping_rates(Q0)
    assert viscous == pytest.approx(scipy.linalg.eigh(np.diag(b), M, eigvals_only=True)[-1], rel=1e-9)
    values, vectors = scipy.linalg.eigh(np.diag(b + c / COULOMB_VELOCITY), M)
    assert smooth == pytest.approx(values[-1], rel=1e-9)
    loads = np.abs(np.sqrt(b + c / COULOMB_VELOCITY) * (M @ vectors[:, -1]))  # D^1/2 w, w = M v normalised
    assert joint == int(np.argmax(loads))


def _run(viscous: float, coulomb: float = 0.0, dt: float = 1e-3, duration: float = 0.2):
    robot = paper_robot("sim_leader_2")
    team = Team([Leader("L", paper_controller(robot, torque_limit=20.0), Q0,
                        reference=Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1]))])
    plant = PinocchioPlant(robot.model, name="L", viscous_friction=viscous, coulomb_friction=coulomb)
    return simulate(team, duration, dt, plants={"L": plant})


def _unit_rate() -> float:
    robot = paper_robot("sim_leader_2")
    return PinocchioPlant(robot.model, name="L", viscous_friction=1.0).damping_rates(Q0)[0][0]


def test_viscous_friction_beyond_the_steps_interval_is_refused_and_would_diverge(monkeypatch):
    """At 0.9 of RK4's bound the run completes; at 1.1 it is refused before a step, naming the
    robot, the joint and the step that would do; with the check taken out the same run diverges."""
    limit, dt = INTEGRATORS["rk4"]().damping_limit, 1e-3
    b_inside, b_outside = 0.9 * limit / dt / _unit_rate(), 1.1 * limit / dt / _unit_rate()
    inside = _run(b_inside)
    assert np.all(np.isfinite(inside.robots[0].q))
    with pytest.raises(ConfigurationError, match=r"robot 'L': the plant's viscous friction .*\(joint '") as error:
        _run(b_outside)
    assert error.value.robot == "L" and error.value.key == "viscous_friction" and error.value.joint is not None
    finer = re.search(r"Give dt = ([0-9.e-]+) s \(0\.001 / (\d+)\) or less", str(error.value))
    assert finer and float(finer[1]) == pytest.approx(1e-3 / int(finer[2]))
    assert np.all(np.isfinite(_run(b_outside, dt=float(finer[1])).robots[0].q))  # the step it names runs
    monkeypatch.setattr("robot_containment.sim.engine.check_plant_step", lambda *args: None)
    with pytest.raises(DivergenceError):
        _run(b_outside)


def test_a_stiff_smooth_coulomb_term_is_warned_about_with_its_joint():
    robot = paper_robot("sim_leader_2")
    c = 1.2 * INTEGRATORS["rk4"]().damping_limit / 1e-3 / _unit_rate() * COULOMB_VELOCITY
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _run(0.0, coulomb=c, duration=0.01)
    found = [w.message for w in caught if isinstance(w.message, DiscreteTimeWarning) and "Coulomb" in str(w.message)]
    assert len(found) == 1 and found[0].robot == "L" and found[0].joint in robot.joint_names
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _run(0.0, coulomb=0.8 * c / 1.2, duration=0.01)
    assert not [w for w in caught if "Coulomb" in str(w.message)]


def _mujoco_run(viscous: float, integrator: str = "rk4", duration: float = 0.2):
    from robot_containment.sim.mujoco_plant import MujocoPlant

    robot = paper_robot("sim_leader_2")
    team = Team([Leader("L", paper_controller(robot, torque_limit=20.0), Q0,
                        reference=Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1]))])
    plant = MujocoPlant.for_robot(robot, 1e-3, viscous_friction=viscous, integrator=integrator)
    return simulate(team, duration, 1e-3, control_period=1e-3, plants={"L": plant})


def test_mujocos_rk4_is_held_to_the_same_damping_bound_and_its_implicit_integrators_are_not(monkeypatch, tmp_path):
    """MuJoCo's RK4 steps joint damping explicitly, as the package's RK4 does (its Euler and
    implicitfast do not): the rate is lambda_max(M^-1 diag(b)) with MuJoCo's own M (scipy's
    generalized eigenvalues), at 0.9 of RK4's bound a run completes, at 1.1 it is refused naming
    the robot, the joint and implicitfast, and with the check taken out it diverges (MuJoCo's
    warning in the error, not in a MUJOCO_LOG.TXT of the working directory, and the user's own
    warning handler left as it was); implicitfast runs three times beyond the bound."""
    mujoco = pytest.importorskip("mujoco")
    from robot_containment.sim.mujoco_plant import MujocoPlant

    robot = paper_robot("sim_leader_2")
    unit = MujocoPlant.for_robot(robot, 1e-3, viscous_friction=1.0)
    (rate, _), (smooth, _) = unit.damping_rates(Q0)
    assert rate == pytest.approx(scipy.linalg.eigh(np.eye(3), unit.mass_matrix(Q0), eigvals_only=True)[-1], rel=1e-9)
    assert smooth == 0.0  # frictionloss is the solver's constraint, not a smooth slope
    limit = INTEGRATORS["rk4"]().damping_limit
    assert unit.damping_limit == limit
    inside = _mujoco_run(0.9 * limit / 1e-3 / rate)
    assert np.all(np.isfinite(inside.robots[0].q))
    outside = 1.1 * limit / 1e-3 / rate
    with pytest.raises(ConfigurationError, match=r"robot 'L': .*MuJoCo's rk4 .*implicitfast") as error:
        _mujoco_run(outside)
    assert error.value.robot == "L" and error.value.key == "viscous_friction" and error.value.joint in robot.joint_names
    implicit = _mujoco_run(3 * outside, integrator="implicitfast")
    assert np.all(np.isfinite(implicit.robots[0].q)) and np.abs(implicit.robots[0].qd).max() < 50.0
    monkeypatch.setattr(MujocoPlant, "check_step", lambda *args: None)
    monkeypatch.chdir(tmp_path)
    theirs: list[str] = []
    mujoco.set_mju_user_warning(theirs.append)  # a handler of the user's own
    try:
        with pytest.raises(DivergenceError, match=r"\(MuJoCo: Nan, Inf or huge value in QACC") as diverged:
            _mujoco_run(outside)
        said = re.search(r"near t = ([0-9.]+) s .*Time = ([0-9.]+)\.", str(diverged.value))
        assert said and float(said[1]) == pytest.approx(float(said[2]) + 1e-3, abs=2e-4)  # the step's time, not 0 after the reset
        assert mujoco.get_mju_user_warning() == theirs.append and theirs == []  # restored, and not called
    finally:
        mujoco.set_mju_user_warning(None)
    assert list(tmp_path.iterdir()) == []  # MuJoCo's default handler would append to MUJOCO_LOG.TXT here
