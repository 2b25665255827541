"""Loading arm models: a URDF file, a URDF string or an `example_robot_data` name.

Everything that turns a source into a Pinocchio model the controller can use lives here:
reading and validating the XML before Pinocchio sees it (`validation.UrdfDocument`), rewriting
it (URDF `continuous` joints become one-coordinate revolute joints without position limits),
resolving meshes offline, keeping a subset of the joints and locking the others (a floating
base included), and validating the built model (`validation.validate_model`).

example_robot_data robots whose loader only reads a URDF go through the same XML pipeline:
their URDF file, their mesh folder, their floating base (a `root_joint` free flyer, as the
loader adds it) and their rotor parameters (armature from the SRDF, as the loader reads them)
are taken from the loader *class*, which is not instantiated (instantiating builds the full
model, visual and collision geometry and the collision pairs). Loaders that do more (an SDF
file, a custom `__init__`) are instantiated and their model is validated. ::

    loaded = load_model("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    loaded.model, loaded.visual_model, loaded.name
    loaded = load_model("baxter", joints=["left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2"])
"""

from __future__ import annotations

import copy
import difflib
import importlib
import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Collection, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import pinocchio as pin

from ..errors import MeshNotFoundError, ModelError
from .validation import (
    JointSelection,
    UrdfDocument,
    select_joints,
    unsupported_joint_error,
    validate_model,
)

ROOT_JOINT = "root_joint"  # the name Pinocchio (and example_robot_data) give an added floating base


@dataclass(frozen=True)
class LoadedModel:
    """A model ready for `Robot`: fixed base, one coordinate per joint.

    Attributes:
        model: The Pinocchio model (the caller owns it; `Robot` copies it).
        visual_model: Visual geometry for the viewer, or None.
        name: A name for messages and logs.
        source: Where it came from (a path, "<URDF string>" or "example_robot_data:<name>").
        locked_joints: The joints that were locked, in the full model's order.
        unbounded_joints: The URDF `continuous` joints kept (revolute, limits +-inf).
    """

    model: pin.Model
    visual_model: pin.GeometryModel | None
    name: str
    source: str
    locked_joints: tuple[str, ...] = ()
    unbounded_joints: tuple[str, ...] = ()


@dataclass(frozen=True)
class ExampleRobot:
    """Where an example_robot_data robot's files are, read from its loader class.

    Attributes:
        name: The robot's name in `ROBOTS`.
        loader: The loader class.
        urdf_path: The URDF file, or None when the loader reads an SDF file.
        package_dir: The folder `package://` mesh paths resolve in.
        free_flyer: Whether the loader adds a floating base (`root_joint`).
        srdf_path: The SRDF file, or None.
        rotor_parameters: Whether the loader reads rotor inertias and gear ratios from the SRDF.
        custom: Whether the loader's `__init__` changes the model beyond reading the files
            (then the loader is instantiated).
    """

    name: str
    loader: Any  # example_robot_data's loader class (untyped)
    urdf_path: Path | None
    package_dir: Path | None
    free_flyer: bool
    srdf_path: Path | None
    rotor_parameters: bool
    custom: bool


def shipped_urdf_dir() -> Path:
    """The folder of the paper's URDF files: installed as `robot_containment/urdf/` (package
    data mapped from the top-level `urdf/`), or `urdf/` of a source checkout."""
    package = Path(__file__).resolve().parent.parent
    installed = package / "urdf"
    return installed if installed.is_dir() else package.parent / "urdf"


# ------------------------------------------------------------------ entry point
def load_model(
    source: str | Path,
    *,
    joints: Sequence[str] | None = None,
    locked_joints: Sequence[str] = (),
    locked_configuration: Mapping[str, float | Sequence[float]] | None = None,
    package_dirs: Sequence[str | Path] = (),
    load_geometry: bool = True,
    name: str | None = None,
) -> LoadedModel:
    """Load an arm from a URDF path, a URDF string (text starting with '<') or an
    example_robot_data name, validate it and keep the joints the controller will use.

    Args:
        source: The URDF file, the URDF text, or a robot name of example_robot_data.
        joints: Keep only these joints, in the model's order, and lock every other one (a
            floating base included); None keeps all joints but `locked_joints`.
        locked_joints: Joints to lock (when `joints` is None); a floating base
            (`root_joint`) can be locked too.
        locked_configuration: Positions [rad or m] at which locked joints are held, by joint
            name (a free flyer takes [x, y, z, qx, qy, qz, qw]); the others are held at the
            neutral configuration.
        package_dirs: Folders to resolve `package://` mesh paths in (with ROS_PACKAGE_PATH).
        load_geometry: Also build the visual model (needed by the viewer).
        name: Name for messages; default: the model's name.

    Returns:
        The `LoadedModel`: fixed base, revolute or prismatic joints only (nq == nv).

    Raises:
        ModelError: The source cannot be read, is not a valid URDF, describes a physically
            invalid model (see `validation`), names unknown joints, or leaves a model the
            controller cannot handle; the message names the link or joint and the fix.
        MeshNotFoundError: A mesh does not resolve to a file.
    """
    dirs = _check_arguments(source, package_dirs, load_geometry, name, locked_configuration)
    selected: Collection[str] | None = joints
    if joints is not None and not isinstance(joints, (str, bytes)):
        try:  # a generator is read once; a set has no order to check
            selected = set(joints) if isinstance(joints, (set, frozenset)) else list(joints)
        except TypeError:
            pass  # select_joints explains
    if isinstance(source, Path):
        text, is_path = str(source), True
    else:
        text, is_path = source, False
    if not is_path and text.lstrip().startswith("<"):
        return _load_xml(text, "<URDF string>", Path.cwd(), dirs, selected, locked_joints, locked_configuration,
                         load_geometry, name)
    path = Path(text)
    if is_path or path.suffix.lower() in (".urdf", ".xml") or path.exists() or os.sep in text or "/" in text:
        return _load_xml(_read_file(path), str(path), path.parent, dirs, selected, locked_joints, locked_configuration,
                         load_geometry, name)
    robot = example_robot(text)
    if robot.urdf_path is None or robot.custom:
        return _load_with_loader(robot, selected, locked_joints, locked_configuration, load_geometry, name)
    rotor_srdf = robot.srdf_path if robot.rotor_parameters else None
    return _load_xml(_read_file(robot.urdf_path), f"example_robot_data:{robot.name}", robot.urdf_path.parent,
                     dirs + [cast(Path, robot.package_dir)], selected, locked_joints, locked_configuration, load_geometry,
                     name or robot.name, free_flyer=robot.free_flyer, rotor_srdf=rotor_srdf)


def _check_arguments(source: Any, package_dirs: Any, load_geometry: Any, name: Any, locked_configuration: Any) -> list[Path]:
    if not isinstance(source, (str, Path)) or not str(source).strip():
        raise ModelError(f"source {source!r} is not a model: give a URDF file path, URDF text (starting with '<') or "
                         "an example_robot_data robot name such as 'panda'", value=source, key="source")
    if not isinstance(load_geometry, bool):
        raise ModelError(f"load_geometry must be True or False, not {load_geometry!r}", value=load_geometry,
                         key="load_geometry")
    if name is not None and (not isinstance(name, str) or not name.strip()):
        raise ModelError(f"name must be a non-empty string, not {name!r}", value=name, key="name")
    if locked_configuration is not None and not isinstance(locked_configuration, Mapping):
        raise ModelError(f"locked_configuration must map joint names to positions, e.g. {{'joint_1': 0.5}}, not "
                         f"{locked_configuration!r}", value=locked_configuration, key="locked_configuration")
    if isinstance(package_dirs, (str, Path)):
        package_dirs = [package_dirs]
    try:
        items = list(package_dirs)
    except TypeError:
        raise ModelError(f"package_dirs must be a list of folders, not {package_dirs!r}", value=package_dirs,
                         key="package_dirs") from None
    for item in items:
        if not isinstance(item, (str, Path)):
            raise ModelError(f"package_dirs holds {item!r}, which is not a folder path; give a list of folders",
                             value=item, key="package_dirs")
    return [Path(p) for p in items]


def _read_file(path: Path) -> str:
    if not path.is_file():
        shipped = shipped_urdf_dir() / path.name
        hint = f" A shipped model of that name exists: {shipped}." if shipped.is_file() else ""
        if not hint and path.parent == Path(".") and _erd_names_like(path.stem) == [path.stem]:
            hint = f" An example_robot_data robot named '{path.stem}' exists: give source='{path.stem}'."
        raise ModelError(f"URDF file '{path}' does not exist; check the path.{hint}", value=str(path))
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ModelError(f"URDF file '{path}' is not UTF-8 text (byte {exc.start}: {exc.reason}); save it as UTF-8",
                         value=str(path)) from exc
    except OSError as exc:
        raise ModelError(f"URDF file '{path}' cannot be read ({exc.strerror}); check its permissions",
                         value=str(path)) from exc


# --------------------------------------------------------------------- the XML
def _load_xml(xml: str, label: str, base_dir: Path, package_dirs: list[Path], joints: Collection[str] | None,
              locked_joints: Sequence[str], locked_configuration: Mapping[str, Any] | None, load_geometry: bool,
              name: str | None, *, free_flyer: bool = False,
              rotor_srdf: Path | None = None) -> LoadedModel:
    """The common pipeline: check the XML, build, lock, check the result."""
    if "\x00" in xml:
        raise ModelError(f"{label} contains a NUL character, which XML does not allow; fix the URDF", value=label)
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ModelError(f"{label} is not well-formed XML ({exc}); fix the URDF", value=str(exc)) from exc
    document = UrdfDocument.parse(root, label)
    movable = document.movable_joint_names
    names = ([ROOT_JOINT] if free_flyer else []) + movable
    fixed = [j for j in document.joints if j not in movable]
    selection = select_joints(names, joints, locked_joints, label, fixed=fixed)
    if free_flyer and ROOT_JOINT in selection.kept:
        raise unsupported_joint_error(label, ROOT_JOINT, "JointModelFreeFlyer", names)
    document.check(selection)
    root, unbounded = continuous_as_revolute_tree(root)
    text = ET.tostring(root, encoding="unicode")
    model = _build_model(text, label, free_flyer)
    if unbounded:
        lower, upper = model.lowerPositionLimit, model.upperPositionLimit
        for joint_name in unbounded:
            index = model.joints[model.getJointId(joint_name)].idx_q
            lower[index], upper[index] = -np.inf, np.inf
        model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    if rotor_srdf is not None:
        _load_rotor_parameters(model, rotor_srdf, label)
    visual = _build_visual(model, text, root, label, base_dir, package_dirs) if load_geometry else None
    reduced, reduced_visual = _reduce(model, visual, selection, locked_configuration, label, joints)
    validate_model(reduced, label, name=name or reduced.name)
    kept = set(selection.kept)
    return LoadedModel(reduced, reduced_visual, name or model.name, label, selection.locked,
                       tuple(j for j in unbounded if j in kept))


@contextmanager
def _stderr_captured() -> Iterator[list[str]]:
    """Capture what C and C++ code writes to file descriptor 2 (urdfdom prints its reasons
    there, then Pinocchio raises a generic error). Yields a list that holds the text after
    the block. If fd 2 cannot be redirected, nothing is captured."""
    out: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield out
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            out.append(sink.read().decode("utf-8", errors="replace"))


def _urdfdom_reason(captured: str) -> str:
    """urdfdom's messages without its source-line trailers ("at line 176 in .../joint.cpp")."""
    lines = [line.strip() for line in captured.splitlines()]
    lines = [line.removeprefix("Error:").strip() for line in lines if line and not line.startswith("at line ")]
    return "; ".join(lines)


def _build_model(xml: str, label: str, free_flyer: bool) -> pin.Model:
    failure: Exception | None = None
    with _stderr_captured() as captured:
        try:
            model = (pin.buildModelFromXML(xml, pin.JointModelFreeFlyer(), ROOT_JOINT) if free_flyer
                     else pin.buildModelFromXML(xml))
        except Exception as exc:
            failure = exc
    text = captured[0] if captured else ""
    reason = _urdfdom_reason(text)
    if failure is not None:
        detail = f"{reason} ({failure})" if reason else str(failure)
        raise ModelError(f"{label} is not a valid URDF: {detail}; fix the URDF", value=detail) from failure
    if "Error" in text:  # urdfdom reported an error but built a model anyway: do not hide it
        raise ModelError(f"{label}: the URDF parser reported: {reason}; fix the URDF", value=reason)
    if text:  # warnings: pass them on
        sys.stderr.write(text)
    return model


def _load_rotor_parameters(model: pin.Model, srdf: Path, label: str) -> None:
    """Rotor inertia and gear ratio from the SRDF, and the armature I_rotor n^2 on M's diagonal
    (as example_robot_data's loader does)."""
    failure: Exception | None = None
    with _stderr_captured() as captured:
        try:
            pin.loadRotorParameters(model, str(srdf), False)
        except Exception as exc:
            failure = exc
    if failure is not None:
        reason = _urdfdom_reason(captured[0]) if captured else ""
        raise ModelError(f"{label}: the rotor parameters of '{srdf}' cannot be read ({reason or failure})",
                         value=str(srdf)) from failure
    rotor = np.asarray(model.rotorInertia, dtype=float).ravel()
    ratio = np.asarray(model.rotorGearRatio, dtype=float).ravel()
    model.armature = rotor * ratio**2


def continuous_as_revolute_tree(root: ET.Element) -> tuple[ET.Element, list[str]]:
    """URDF `continuous` joints as `revolute` ones, on a copy of the parsed XML (one coordinate;
    Pinocchio would make a continuous joint a two-coordinate (cos, sin) joint). Returns the new
    tree and the names of the joints changed; their limits are set to +-inf after parsing.
    Without a `<limit>` the effort limit is 0 (URDF's default): give torque bounds explicitly."""
    changed = []
    root = copy.deepcopy(root)
    for joint in root.findall("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
        limit.set("lower", "-1")  # placeholders for the parser, replaced by -inf / +inf
        limit.set("upper", "1")
        changed.append(str(joint.get("name")))
    return root, changed


# ---------------------------------------------------------------------- meshes
def _mesh_search_dirs(package_dirs: Sequence[str | Path]) -> list[Path]:
    dirs = [Path(p) for p in package_dirs]
    dirs += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return dirs


def check_meshes(urdf_xml: str | ET.Element, base_dir: Path, package_dirs: Sequence[str | Path]) -> None:
    """Raise `MeshNotFoundError` naming the paths tried for the first visual mesh that does not
    resolve (collision meshes are not loaded, so they are not checked)."""
    root = ET.fromstring(urdf_xml) if isinstance(urdf_xml, str) else urdf_xml
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None:
                continue
            filename = mesh.get("filename", "")
            if filename.startswith("package://"):
                relative = filename[len("package://"):]
                candidates = []
                for d in _mesh_search_dirs(package_dirs):
                    candidates += [d / relative, d / relative.split("/", 1)[-1]]
            elif filename.startswith("file://"):
                candidates = [Path(filename[len("file://"):])]
            else:
                candidates = [base_dir / filename]
            if not any(c.is_file() for c in candidates):
                tried = ", ".join(str(c) for c in candidates) or "(no package folder given)"
                raise MeshNotFoundError(
                    f"link '{link.get('name')}': mesh '{filename}' cannot be resolved; tried: {tried}. Pass "
                    "package_dirs=[folder that holds the package] (or set ROS_PACKAGE_PATH), or load_geometry=False "
                    "if you do not need the viewer",
                    joint=link.get("name"), value=filename, link=link.get("name"),
                )


def _build_visual(model: pin.Model, xml: str, root: ET.Element, label: str, base_dir: Path,
                  package_dirs: list[Path]) -> pin.GeometryModel:
    """The visual model of `xml` (whose parsed tree is `root`), after checking its meshes resolve."""
    check_meshes(root, base_dir, package_dirs)
    dirs = [str(d) for d in _mesh_search_dirs(package_dirs)] + [str(base_dir)]
    failure: Exception | None = None
    with _stderr_captured() as captured:
        try:
            visual = pin.buildGeomFromUrdfString(model, xml, pin.GeometryType.VISUAL, package_dirs=dirs)
        except Exception as exc:
            failure = exc
    if failure is not None:
        reason = _urdfdom_reason(captured[0]) if captured else ""
        detail = f"{reason} ({failure})" if reason else str(failure)
        raise MeshNotFoundError(f"{label}: the visual geometry cannot be built: {detail}; fix the meshes, or pass "
                                "load_geometry=False if you do not need the viewer", value=detail) from failure
    for geometry in visual.geometryObjects:
        if "/" in geometry.meshPath and not Path(geometry.meshPath).is_file():  # primitives are "BOX", "SPHERE", ...
            raise MeshNotFoundError(f"{label}: mesh '{geometry.meshPath}' of '{geometry.name}' was not found; pass "
                                    "package_dirs=[...] or load_geometry=False", value=geometry.meshPath)
    return visual


# ---------------------------------------------------------------------- locking
def _locked_positions(model: pin.Model, selection: JointSelection, locked_configuration: Mapping[str, Any] | None,
                      label: str) -> np.ndarray:
    """The full model's configuration with the locked joints at their given or neutral positions."""
    q_ref = pin.neutral(model)
    names = list(selection.all_joints)
    for joint, value in (locked_configuration or {}).items():
        if not isinstance(joint, str) or not model.existJointName(joint):
            raise ModelError(f"{label}: locked_configuration names joint {joint!r}, which does not exist; joints are "
                             f"{names}", joint=str(joint), value=value, key="locked_configuration")
        if joint not in selection.locked:
            raise ModelError(f"{label}: locked_configuration names joint '{joint}', which is not locked (it is kept); "
                             f"give a kept joint's position in the state q instead, or lock it; joints are {names}",
                             joint=joint, value=value, key="locked_configuration")
        j = model.getJointId(joint)
        nq, idx = model.joints[j].nq, model.joints[j].idx_q
        try:
            values = np.atleast_1d(np.asarray(value, dtype=float))
        except (TypeError, ValueError):
            values = np.zeros(0)
        if values.shape != (nq,) or not np.all(np.isfinite(values)):
            what = "a finite number [rad or m]" if nq == 1 else f"{nq} finite numbers"
            raise ModelError(f"{label}: locked_configuration['{joint}'] = {value!r} must be {what}; joints are "
                             f"{names}", joint=joint, value=value, key="locked_configuration")
        if nq == 1:
            low, high = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
            if not low <= values[0] <= high:
                raise ModelError(f"{label}: locked_configuration['{joint}'] = {values[0]:g} is outside the joint's "
                                 f"limits [{low:g}, {high:g}]; choose a position inside them; joints are {names}",
                                 joint=joint, value=float(values[0]), key="locked_configuration")
        if model.joints[j].shortname() == "JointModelFreeFlyer":
            norm = float(np.linalg.norm(values[3:]))
            if not math.isclose(norm, 1.0, rel_tol=0, abs_tol=1e-6):
                raise ModelError(f"{label}: locked_configuration['{joint}'] has the quaternion {values[3:].tolist()} "
                                 f"of norm {norm:g}; give a unit quaternion (qx, qy, qz, qw), e.g. [0, 0, 0, 1]",
                                 joint=joint, value=value, key="locked_configuration")
        q_ref[idx:idx + nq] = values
    return q_ref


def _reduce(model: pin.Model, visual: pin.GeometryModel | None, selection: JointSelection,
            locked_configuration: Mapping[str, Any] | None, label: str,
            joints: Collection[str] | None) -> tuple[pin.Model, pin.GeometryModel | None]:
    """Lock the selection's locked joints at the neutral configuration, overridden by
    `locked_configuration`; check that `joints=[...]` was given in the model's order."""
    q_ref = _locked_positions(model, selection, locked_configuration, label)
    ids = [model.getJointId(j) for j in selection.locked]
    try:
        if not ids:
            reduced, reduced_visual = model, visual
        elif visual is None:
            reduced, reduced_visual = pin.buildReducedModel(model, ids, q_ref), None
        else:
            reduced, (reduced_visual,) = pin.buildReducedModel(model, [visual], ids, q_ref)
    except ValueError as exc:  # Pinocchio: "Several frames match the filter" when a joint and a link share a name
        names = [f.name for f in model.frames]
        shared = sorted({n for n in names if names.count(n) > 1})
        raise ModelError(
            f"{label}: Pinocchio cannot lock {list(selection.locked)} in this model ({exc}); frames {shared} are named "
            "twice (a joint and a link of the same name): rename one of them in the URDF",
            joint=shared[0] if shared else None, value=str(exc)) from exc
    kept = list(reduced.names)[1:]
    if isinstance(joints, Sequence) and list(joints) != kept:
        raise ModelError(f"{label}: joints={list(joints)} are not in the model's order; q follows the model's order, "
                         f"so write joints={kept}; the model's joints are {list(selection.all_joints)}",
                         value=list(joints), key="joints")
    return reduced, reduced_visual


# -------------------------------------------------------- example_robot_data
def _robots_table() -> tuple[Mapping[str, Any], object]:
    """`ROBOTS` and the module holding `getModelPath`, from example_robot_data (<= 5: one
    package) or example-robot-data-loaders (>= 6: the Python loaders, same module name, or
    `example_robot_data_loaders`)."""
    errors = []
    for module_name in ("example_robot_data.robots_loader", "example_robot_data",
                        "example_robot_data_loaders.robots_loader", "example_robot_data_loaders"):
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            errors.append(f"{module_name}: {exc}")
            continue
        robots = getattr(module, "ROBOTS", None)
        if isinstance(robots, Mapping):
            return robots, module
    raise ModelError("example_robot_data robots need the packages example-robot-data and example-robot-data-loaders "
                     f"(pip install example-robot-data-loaders); importing them failed: {'; '.join(errors)}")


def _erd_names_like(text: str) -> list[str]:
    """example_robot_data names close to `text` (case-insensitive), best first; [] without erd."""
    try:
        robots, _ = _robots_table()
    except ModelError:
        return []
    by_lower = {n.lower(): n for n in robots}
    if text.lower() in by_lower:
        return [by_lower[text.lower()]]
    return [by_lower[n] for n in difflib.get_close_matches(text.lower(), list(by_lower), n=1, cutoff=0.75)]


def _model_dir(loader: Any, relative: str, module: object) -> Path:
    """The folder above `<robot>_description` (example_robot_data's `robots/` folder)."""
    if getattr(loader, "model_path", None):
        return Path(loader.model_path)
    finder = getattr(module, "getModelPath", None) or getattr(sys.modules.get(loader.__module__), "getModelPath", None)
    if finder is not None:
        try:
            return Path(finder(relative))
        except OSError:
            pass
    for base in sys.path:
        candidate = Path(base, "..", "..", "..", "share", "example-robot-data", "robots")
        if (candidate / relative).exists():
            return candidate.resolve()
    raise ModelError(f"example_robot_data's file '{relative}' is not installed; reinstall example-robot-data",
                     value=relative)


def example_robot(robot_name: str) -> ExampleRobot:
    """Where an example_robot_data robot's files are (without instantiating its loader).

    Args:
        robot_name: A key of `example_robot_data.robots_loader.ROBOTS`, e.g. "kinova".

    Returns:
        The `ExampleRobot`.

    Raises:
        ModelError: No such robot (the message lists them), or its files are missing.
    """
    robots, module = _robots_table()
    loader = robots.get(robot_name)
    if loader is None:
        close = _erd_names_like(robot_name)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ModelError(f"'{robot_name}' is neither a URDF file nor an example_robot_data robot.{hint} Give a path to "
                         f"a .urdf file or one of {sorted(robots)}", value=robot_name)
    base = next((b for b in loader.__mro__ if b.__name__ == "RobotLoader"), None)
    custom = base is None or loader.__init__ is not base.__init__
    urdf_file = getattr(loader, "urdf_filename", "")
    sdf_file = getattr(loader, "sdf_filename", "")
    if not urdf_file or sdf_file:
        free_flyer = bool(getattr(loader, "free_flyer", False))
        return ExampleRobot(robot_name, loader, None, None, free_flyer, None, False, True)
    relative = os.path.join(loader.path, loader.urdf_subpath, urdf_file)
    model_dir = _model_dir(loader, relative, module)
    srdf_file = getattr(loader, "srdf_filename", "")
    srdf = (model_dir / loader.path / loader.srdf_subpath / srdf_file).resolve() if srdf_file else None
    return ExampleRobot(robot_name, loader, (model_dir / relative).resolve(), (model_dir / ".." / "..").resolve(),
                        bool(loader.free_flyer), srdf if srdf is not None and srdf.is_file() else None,
                        bool(getattr(loader, "has_rotor_parameters", False)), custom)


def _load_with_loader(robot: ExampleRobot, joints: Collection[str] | None, locked_joints: Sequence[str],
                      locked_configuration: Mapping[str, Any] | None, load_geometry: bool,
                      name: str | None) -> LoadedModel:
    """Instantiate a loader that does more than read a URDF (SDF, custom __init__), then lock
    and validate its model."""
    label = f"example_robot_data:{robot.name}"
    with _stderr_captured() as captured:
        try:
            wrapper = robot.loader().robot
        except Exception as exc:
            failure: Exception | None = exc
        else:
            failure = None
    if failure is not None:
        reason = _urdfdom_reason(captured[0]) if captured else ""
        raise ModelError(f"{label} cannot be loaded: {reason or failure}", value=robot.name) from failure
    model, visual = wrapper.model, (wrapper.visual_model if load_geometry else None)
    names = list(model.names)[1:]
    selection = select_joints(names, joints, locked_joints, label)
    if robot.urdf_path is not None and robot.urdf_path.is_file():  # the file's physics, as far as it applies
        document = UrdfDocument.parse(_read_file(robot.urdf_path), label)
        document.check(selection)  # it ignores kept joints the file does not have (a loader's extra joints)
    reduced, reduced_visual = _reduce(model, visual, selection, locked_configuration, label, joints)
    validate_model(reduced, label, name=name or robot.name)
    return LoadedModel(reduced, reduced_visual, name or robot.name, label, selection.locked)
