"""Plant kinds by name, and how a run builds and steps the plants of a team.

`PLANT_KINDS` maps the names of `simulate(plant=...)`, the scenario key `plant` and the
command's `--plant` to the plant classes (imported when used: MuJoCo only for "mujoco"). A new
plant is one class deriving from `OdePlant` or `SteppedPlant` (`sim/plant.py`) with `for_robot`,
and one entry there. A run's `integrator` names how its plants are stepped (`integrator_options`):
the package's integrators integrate ODE plants, a stepped kind lists its own
(`SteppedPlant.INTEGRATORS`: MuJoCo's), the plants the run builds of that kind step with the one
named, and a stepped plant given by hand must already step with it.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from ..errors import ConfigurationError
from .plant import Plant, SteppedPlant

if TYPE_CHECKING:
    from ..model.robot import Robot
    from ..team.graph import Team
    from .integrators import Integrator

#: Plant kinds by name: "module:class" of the class whose `for_robot` builds the plant of a robot.
PLANT_KINDS = {"pinocchio": "robot_containment.sim.plant:PinocchioPlant",
               "mujoco": "robot_containment.sim.mujoco_plant:MujocoPlant"}


def plant_class(kind: str) -> type[Plant]:
    """The class of the plant kind `kind` (`PLANT_KINDS`).

    Raises:
        ConfigurationError: An unknown kind.
    """
    if not isinstance(kind, str) or kind not in PLANT_KINDS:
        raise ConfigurationError(f"plant = {kind!r} is unknown; use one of {list(PLANT_KINDS)}", key="plant",
                                 value=kind)
    module, _, name = PLANT_KINDS[kind].partition(":")
    cls: type[Plant] = getattr(importlib.import_module(module), name)
    return cls


def integrator_names(kind: str) -> tuple[str, ...]:
    """The integrators by name that step plants of kind `kind`: the package's for an ODE kind
    (the run integrates them), the kind's own for a stepped kind (`SteppedPlant.INTEGRATORS`).

    Raises:
        ConfigurationError: An unknown kind.
    """
    cls = plant_class(kind)
    if issubclass(cls, SteppedPlant):
        return cls.INTEGRATORS
    from .integrators import INTEGRATORS

    return tuple(INTEGRATORS)


def all_integrator_names() -> tuple[str, ...]:
    """Every name that steps some plant kind (`integrator_names`), in `PLANT_KINDS` order."""
    return tuple(dict.fromkeys(name for kind in PLANT_KINDS for name in integrator_names(kind)))


def integrator_options(kind: str, integrator: str | Integrator | None) -> dict[str, str]:
    """The `for_robot` options that make the plants a run builds of kind `kind` step with the run's
    `integrator` (a name, or an `Integrator` by its name; None: the kind's default): none for an
    ODE kind (the run integrates them; any `Integrator` instance does), {"integrator": name} for
    a stepped kind. `simulate`, the scenario schema and the `check` command apply this one rule.

    Raises:
        ConfigurationError: A name that does not step this kind, naming the kind's integrators and,
            when another kind has it, that kind.
    """
    from .integrators import Integrator

    names = integrator_names(kind)
    stepped = issubclass(plant_class(kind), SteppedPlant)
    if integrator is None or (isinstance(integrator, Integrator) and not stepped):
        return {}
    name = _name(integrator)
    if name not in names:
        others = [k for k in PLANT_KINDS if k != kind and name in integrator_names(k)]
        hint = f" ({name!r} steps a {others[0]} plant: plant = {others[0]!r})" if others else ""
        raise ConfigurationError(f"integrator = {name!r} does not step a {kind} plant; use one of {list(names)}{hint}",
                                 key="integrator", value=name)
    return {"integrator": name} if stepped else {}


def _name(integrator: str | Integrator) -> str:
    """An integrator's name (an `Integrator` by its `name`)."""
    return integrator if isinstance(integrator, str) else integrator.name


def stepper(plant: Plant, integrator: str | Integrator | None) -> str:
    """The name of the integrator that steps `plant` in a run with `integrator` (None: RK4): a
    stepped plant's own (its kind without a choice), else the run's (for reports)."""
    if isinstance(plant, SteppedPlant):
        return plant.integrator or plant.kind
    from .integrators import make_integrator

    return make_integrator(integrator).name


def _given_steps_so(plant: Plant, name: str, integrator: str | Integrator | None) -> None:
    """A stepped plant given by hand already steps with the run's `integrator` (None: any).

    Raises:
        ConfigurationError: It was built with another (a run does not rebuild a given plant).
    """
    if integrator is None or not isinstance(plant, SteppedPlant):
        return
    wanted = _name(integrator)
    if wanted == plant.integrator:
        return
    has = f"steps with {plant.integrator!r}" if plant.integrator else "steps itself, without a choice"
    fix = (f"build the plant with integrator={wanted!r} (e.g. MujocoPlant(..., integrator=...))"
           if wanted in plant.INTEGRATORS else f"{wanted!r} does not step a {plant.kind} plant at all "
           f"({list(plant.INTEGRATORS) or 'it takes none'})")
    raise ConfigurationError(f"robot '{name}': its {plant.kind} plant, given by hand, {has}, and integrator = "
                             f"{wanted!r} does not rebuild it; {fix}, or leave the run's integrator out", robot=name,
                             key="integrator", value=wanted)


def make_plant(kind: str, robot: Robot, dt: float, **options: Any) -> Plant:
    """The plant of kind `kind` for `robot` at step dt [s] (`Plant.for_robot`)."""
    return plant_class(kind).for_robot(robot, dt, **options)


def team_plants(team: Team, plants: Mapping[str, Plant] | None, kind: str, dt: float,
                integrator: str | Integrator | None = None) -> list[Plant]:
    """One plant per member of `team` (team order): `plants[name]` where given, else the plant of
    kind `kind` of the member's robot at step dt [s] stepped by `integrator` (`integrator_options`;
    None: the kind's default). A stepped plant given by hand must already step with `integrator`.

    Raises:
        ConfigurationError: A name that is no member, an object that is no `Plant`, a plant with
            another number of joints than its member's robot, or one plant given to two members.
    """
    given = dict(plants or {})
    plant_class(kind)  # a known kind, also when every plant is given
    options = integrator_options(kind, integrator) if set(team.index) - set(given) else {}
    unknown = sorted(set(given) - set(team.index))
    if unknown:
        raise ConfigurationError(f"plants are given for {unknown}, which are not robots of the team {list(team.index)}",
                                 robot=unknown[0], key="plants", value=unknown)
    owner: dict[int, str] = {}
    result: list[Plant] = []
    for member in team.members:
        plant = given.get(member.name)
        if plant is None:
            result.append(make_plant(kind, member.robot, dt, **options))
            continue
        if not isinstance(plant, Plant):
            raise ConfigurationError(f"robot '{member.name}': its plant must be a Plant (an OdePlant or a SteppedPlant), "
                                     f"got {type(plant).__name__}", robot=member.name, key="plants")
        if plant.dof != member.robot.dof:
            raise ConfigurationError(f"robot '{member.name}': the plant has {plant.dof} joints, its controller's model "
                                     f"{member.robot.dof}; give a plant of the same arm", robot=member.name, key="plants")
        if id(plant) in owner:
            raise ConfigurationError(f"robots '{owner[id(plant)]}' and '{member.name}' share one plant object; each "
                                     "member needs its own", robot=member.name, key="plants", value=owner[id(plant)])
        _given_steps_so(plant, member.name, integrator)
        owner[id(plant)] = member.name
        result.append(plant)
    return result
