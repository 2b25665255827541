"""Expansion into points: reproducible draws, their distributions, the hash that keys stored results."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pytest

from robot_containment.errors import StudyError
from robot_containment.study import points as points_module
from robot_containment.study.distributions import Normal, Uniform
from robot_containment.study.keys import split_key
from robot_containment.study.points import apply_key, point_key, point_seed, scenario_data
from robot_containment.study.runner import prepare
from robot_containment.study.spec import load_study

from .helpers import write_study

DRAWS = """
[overrides]
duration = 0.05
[draws]
samples = {samples}
seed = {seed}
[draws.keys]
"follower.sigma" = {{ distribution = "uniform", center = 1.0, spread = 0.2, per = "joint" }}
"follower.qd0" = {{ distribution = "normal", mean = 0.0, std = 0.1, per = "joint" }}
"leaders[0].lam" = {{ distribution = "choice", values = [0.5, 1.0, 2.0] }}
"""


def test_split_key() -> None:
    assert split_key("leaders[1].q0") == ["leaders", 1, "q0"]
    assert split_key("a.b[0][2].c") == ["a", "b", 0, 2, "c"]
    for bad in ("", "a..b", "a.[1]", "1a", "a[x]"):
        with pytest.raises(StudyError):
            split_key(bad)


def test_apply_key_sets_replaces_and_creates_tables() -> None:
    data = {"leaders": [{"phi": 1.0}, {"phi": 2.0}], "defaults": {"subtask": {"type": "x", "scale": 1}}}
    apply_key(data, "leaders[1].phi", 3.0)
    apply_key(data, "follower.plant.mass_scale", [1.1, 0.9])
    apply_key(data, "defaults.subtask", {"type": "none"})
    assert data == {"leaders": [{"phi": 1.0}, {"phi": 3.0}], "defaults": {"subtask": {"type": "none"}},
                    "follower": {"plant": {"mass_scale": [1.1, 0.9]}}}
    with pytest.raises(StudyError, match="has 2 entries"):
        apply_key(data, "leaders[2].phi", 1.0)
    with pytest.raises(StudyError, match="not a list"):
        apply_key(data, "defaults[0]", 1.0)


def test_a_key_into_a_table_a_robot_inherits_from_defaults_keeps_the_tables_other_keys() -> None:
    """From a stranger's trial: a grid over "follower.adaptation.gamma" with `adaptation = {
    friction = "viscous+coulomb" }` in [defaults] made the follower's table {gamma} alone, so the
    points also estimated no Coulomb friction. The key names the value the run uses."""
    data = {"defaults": {"adaptation": {"friction": "viscous+coulomb"}, "plant": {"mass_scale": 1.2, "viscous_friction": 0.05},
                         "limit_guard": True},
            "leaders": [{"name": "L"}], "follower": {"name": "F", "adaptation": {"gamma": 3.0}}}
    apply_key(data, "leaders[0].adaptation.gamma", 0.5)
    apply_key(data, "leaders[0].plant.mass_scale", 0.9)
    apply_key(data, "follower.adaptation.bandwidth", 2.0)  # the robot's own table: only that key changes
    apply_key(data, "leaders[0].limit_guard.margin", 0.1)  # true is the defaults' table
    assert data["leaders"][0] == {"name": "L", "adaptation": {"friction": "viscous+coulomb", "gamma": 0.5},
                                  "plant": {"mass_scale": 0.9, "viscous_friction": 0.05}, "limit_guard": {"margin": 0.1}}
    assert data["follower"]["adaptation"] == {"gamma": 3.0, "bandwidth": 2.0}
    assert data["defaults"]["adaptation"] == {"friction": "viscous+coulomb"} and data["defaults"]["limit_guard"] is True
    truth = {"defaults": {"adaptation": True}}
    apply_key(truth, "defaults.adaptation.gamma", 2.0)
    assert truth == {"defaults": {"adaptation": {"gamma": 2.0}}}
    off = {"defaults": {"adaptation": False}, "follower": {"name": "F"}}
    apply_key(off, "follower.adaptation.gamma", 2.0)  # false in [defaults]: the follower's own table
    assert off["follower"]["adaptation"] == {"gamma": 2.0}


def test_defaults_keys_reach_the_tables_robots_inherit_whatever_the_order_they_are_given_in() -> None:
    """A robot's key copies the table it inherits; a defaults key given after it (in the overrides or
    a later grid axis) must be in that copy too (a review found it lost)."""
    table = {"defaults": {"adaptation": {"friction": "viscous+coulomb"}}, "follower": {"name": "F"}}
    data = scenario_data(table, {"follower.adaptation.bandwidth": 2.0}, {"defaults.adaptation.gamma": 0.5})
    assert data["follower"]["adaptation"] == {"friction": "viscous+coulomb", "gamma": 0.5, "bandwidth": 2.0}
    assert table == {"defaults": {"adaptation": {"friction": "viscous+coulomb"}}, "follower": {"name": "F"}}
    same = scenario_data(table, {"follower.adaptation.gamma": 2.0}, {"follower.adaptation.gamma": 3.0})
    assert same["follower"]["adaptation"]["gamma"] == 3.0  # a point's value over the overrides


@pytest.mark.slow
def test_draws_are_reproducible_point_by_point(tmp_path: Path) -> None:
    _, _, few = prepare(write_study(tmp_path, DRAWS.format(samples=3, seed=7), "few"))
    _, _, many = prepare(write_study(tmp_path, DRAWS.format(samples=6, seed=7), "many"))
    _, _, other = prepare(write_study(tmp_path, DRAWS.format(samples=3, seed=8), "other"))
    assert [p.params for p in few] == [p.params for p in many[:3]]
    assert [p.key for p in few] == [p.key for p in many[:3]]  # a longer study reuses the stored points
    assert all(a.params["follower.sigma"] != b.params["follower.sigma"] for a, b in zip(few, other))
    for point in many:
        assert point.seed == point_seed(7, point.sample)
        # the row's seed alone reproduces its draws
        rng = np.random.default_rng([point.seed, zlib.crc32(b"follower.sigma")])
        assert point.params["follower.sigma"] == list(rng.uniform(0.8, 1.2, size=3))
        assert len(point.params["follower.qd0"]) == 3 and point.params["leaders[0].lam"] in (0.5, 1.0, 2.0)


def test_distributions_match_their_moments() -> None:
    rng = np.random.default_rng(1)
    uniform = np.array(Uniform("k", "point", 0.8, 1.2).sample(rng, 20000))
    assert uniform.min() >= 0.8 and uniform.max() <= 1.2
    assert abs(uniform.mean() - 1.0) < 6 * 0.4 / np.sqrt(12 * 20000)  # 6 standard errors
    normal = np.array(Normal("k", "point", 0.5, 0.1).sample(rng, 20000))
    assert abs(normal.mean() - 0.5) < 6 * 0.1 / np.sqrt(20000)
    assert abs(normal.std() - 0.1) < 0.005
    assert isinstance(Uniform("k", "point", 0, 1).sample(rng, None), float)


def test_point_key_covers_version_scenario_overrides_and_params(tmp_path: Path, monkeypatch) -> None:
    study = load_study(write_study(tmp_path, "[overrides]\nduration = 0.05\n"))
    key = point_key(study, {"follower.phi": 1.0})
    assert key == point_key(study, {"follower.phi": 1.0}) and len(key) == 20
    assert key != point_key(study, {"follower.phi": 1.0000001})
    assert point_key(study, {"a": 1, "b": 2}) != point_key(study, {"b": 2, "a": 1})  # application order matters
    other = load_study(write_study(tmp_path, "[overrides]\nduration = 0.1\n", "other"))
    assert point_key(other, {"follower.phi": 1.0}) != key
    monkeypatch.setattr(points_module, "__version__", "999.0")
    assert point_key(study, {"follower.phi": 1.0}) != key


@pytest.mark.slow
def test_duplicate_grid_values_run_once(tmp_path: Path) -> None:
    _, _, points = prepare(write_study(tmp_path, '[overrides]\nduration = 0.05\n[grid]\n"follower.phi" = [1.0, 2.0, 1.0]\n'))
    assert [p.params["follower.phi"] for p in points] == [1.0, 2.0] and [p.index for p in points] == [0, 1]


def test_per_link_sizes_come_from_the_built_robots(tmp_path: Path) -> None:
    _, robots, _ = prepare(write_study(tmp_path, "[overrides]\nduration = 0.05\n"))
    assert [(r.name, r.prefix, r.role, r.links, r.joints) for r in robots] == [
        ("L1", "leaders[0]", "leader", 3, 3), ("L2", "leaders[1]", "leader", 3, 3),
        ("L3", "leaders[2]", "leader", 3, 3), ("F", "follower", "follower", 3, 3)]


def test_the_shipped_study_loads(tmp_path: Path) -> None:
    study = load_study("paper-sim-robustness")
    assert study.draws is not None and study.draws.samples == 64
    assert set(study.draws.plant) == {"mass_scale", "inertia_scale", "viscous_friction"}
    assert study.draws.plant["mass_scale"].per == "link"
    assert (study.draws.plant["mass_scale"].low, study.draws.plant["mass_scale"].high) == (0.8, 1.2)
    assert len(study.grid["follower.sigma"]) * len(study.grid["follower.phi"]) == 9


PLANT = """
[overrides]
duration = 0.2
[draws]
samples = 2
seed = 11
robots = {robots}
[draws.plant]
mass_scale = {{ distribution = "{kind}", {args}, per = "link" }}
"""


def test_plant_draws_are_per_robot_and_per_link(tmp_path: Path) -> None:
    _, _, points = prepare(write_study(tmp_path, PLANT.format(robots='["L2", "F"]', kind="uniform",
                                                              args="low = 0.8, high = 1.2")))
    assert [sorted(p.params) for p in points] == [["follower.plant.mass_scale", "leaders[1].plant.mass_scale"]] * 2
    for point in points:
        for value in point.params.values():
            assert len(value) == 3 and all(0.8 <= v <= 1.2 for v in value)
    # the two robots draw independently
    assert points[0].params["follower.plant.mass_scale"] != points[0].params["leaders[1].plant.mass_scale"]


@pytest.mark.slow
def test_a_plant_draw_reaches_the_simulated_plant_only(tmp_path: Path) -> None:
    """Oracle: a mass scale of exactly 1 reproduces the nominal run bit for bit; 1.2 on the follower
    changes the follower's error and leaves the leaders' runs untouched (the controllers keep the model)."""
    from robot_containment.study.runner import run_study

    nominal = run_study(write_study(tmp_path, "[overrides]\nduration = 0.2\n", "nominal"), tmp_path / "n", workers=0,
                        figures=False).table
    unit = run_study(write_study(tmp_path, PLANT.format(robots='["F"]', kind="choice", args="values = [1.0]"), "unit"),
                     tmp_path / "u", workers=0, figures=False).table
    heavy = run_study(write_study(tmp_path, PLANT.format(robots='["F"]', kind="choice", args="values = [1.2]"), "heavy"),
                      tmp_path / "h", workers=0, figures=False).table
    assert list(unit["param:follower.plant.mass_scale[0]"]) == [1.0]  # two identical draws run once
    assert unit["F.error_final"][0] == nominal["F.error_final"][0]
    assert heavy["F.error_final"][0] != nominal["F.error_final"][0]
    for leader in ("L1", "L2", "L3"):
        assert heavy[f"{leader}.error_final"][0] == nominal[f"{leader}.error_final"][0]


def test_sensor_noise_seed_and_control_delay_draws(tmp_path: Path) -> None:
    _, _, points = prepare(write_study(tmp_path, """
        [overrides]
        duration = 0.05
        control_period = 0.002
        sensor_noise = { q = 1e-4, qd = 1e-3 }
        [draws]
        samples = 3
        seed = 2
        [draws.keys]
        "sensor_noise.seed" = { distribution = "seed" }
        control_delay = { distribution = "choice", values = [0, 1, 2] }
        """))
    seeds = [p.params["sensor_noise.seed"] for p in points]
    assert all(isinstance(s, int) and 0 <= s < 2**31 for s in seeds) and len(set(seeds)) == 3
    assert all(p.params["control_delay"] in (0, 1, 2) for p in points)
