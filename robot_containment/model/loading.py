"""Loading arm models: a URDF file, a URDF string or an `example_robot_data` name.

Everything that turns a source into a Pinocchio model the controller can use lives here:
reading and rewriting the XML (URDF `continuous` joints become one-coordinate revolute
joints without position limits), resolving meshes offline, keeping a subset of the joints
and locking the others (a floating base included), and validating the result.

    loaded = load_model("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    loaded.model, loaded.visual_model, loaded.name
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import MeshNotFoundError, ModelError


@dataclass(frozen=True)
class LoadedModel:
    """A model ready for `Robot`: fixed base, one coordinate per joint.

    Attributes:
        model: The Pinocchio model (the caller owns it; `Robot` copies it).
        visual_model: Visual geometry for the viewer, or None.
        name: A name for messages and logs.
        source: Where it came from (a path, "<URDF string>" or "example_robot_data:<name>").
    """

    model: pin.Model
    visual_model: pin.GeometryModel | None
    name: str
    source: str


def shipped_urdf_dir() -> Path:
    """The folder of the paper's URDF files: installed as `robot_containment/urdf/` (package
    data mapped from the top-level `urdf/`), or `urdf/` of a source checkout."""
    package = Path(__file__).resolve().parent.parent
    installed = package / "urdf"
    return installed if installed.is_dir() else package.parent / "urdf"


def load_model(
    source: str | Path,
    *,
    joints: Sequence[str] | None = None,
    locked_joints: Sequence[str] = (),
    locked_configuration: Mapping[str, float] | None = None,
    package_dirs: Sequence[str | Path] = (),
    load_geometry: bool = True,
    name: str | None = None,
) -> LoadedModel:
    """Load an arm from a URDF path, a URDF string (text starting with '<') or an
    example_robot_data name.

    Args:
        source: The URDF file, the URDF text, or a robot name of example_robot_data.
        joints: Keep only these joints and lock every other one (a floating base included);
            None keeps all joints but `locked_joints`.
        locked_joints: Joints to lock (when `joints` is None).
        locked_configuration: Positions [rad or m] at which locked joints are held, by joint
            name; the others are held at the neutral configuration.
        package_dirs: Folders to resolve `package://` mesh paths in (with ROS_PACKAGE_PATH).
        load_geometry: Also build the visual model (needed by the viewer).
        name: Name for messages; default: the model's name.

    Returns:
        The `LoadedModel`.

    Raises:
        ModelError: The source cannot be read, is not a valid URDF, names unknown joints, or
            describes a model the controller cannot handle; the message says how to fix it.
        MeshNotFoundError: A mesh does not resolve to a file.
    """
    text = str(source)
    if text.lstrip().startswith("<"):
        xml, label, base_dir = text, "<URDF string>", Path.cwd()
    else:
        path = Path(text)
        if path.suffix.lower() in (".urdf", ".xml") or path.exists() or os.sep in text:
            if not path.is_file():
                shipped = shipped_urdf_dir() / path.name
                hint = f" A shipped model of that name exists: {shipped}." if shipped.is_file() else ""
                raise ModelError(f"URDF file '{path}' does not exist; check the path.{hint}", value=str(path))
            xml, label, base_dir = path.read_text(), str(path), path.parent
        else:
            return _load_example_robot_data(text, joints, locked_joints, locked_configuration, load_geometry, name)
    model, visual = _model_from_xml(xml, label, base_dir, package_dirs, load_geometry)
    model, visual = _reduce(model, visual, joints, locked_joints, locked_configuration, label)
    return LoadedModel(model, visual, name or model.name, label)


def _load_example_robot_data(robot_name, joints, locked_joints, locked_configuration, load_geometry, name) -> LoadedModel:
    import example_robot_data as erd

    try:
        wrapper = erd.load(robot_name)
    except Exception as exc:  # erd raises ValueError or ImportError depending on the version
        raise ModelError(
            f"'{robot_name}' is neither a URDF file nor an example_robot_data robot ({exc}); "
            "give a path to a .urdf file or a name from example_robot_data.robots_loader.ROBOTS",
            value=robot_name,
        ) from exc
    model, visual = wrapper.model, (wrapper.visual_model if load_geometry else None)
    source = f"example_robot_data:{robot_name}"
    model, visual = _reduce(model, visual, joints, locked_joints, locked_configuration, source)
    return LoadedModel(model, visual, name or robot_name, source)


def _mesh_search_dirs(package_dirs: Sequence[str | Path]) -> list[Path]:
    dirs = [Path(p) for p in package_dirs]
    dirs += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return dirs


def check_meshes(urdf_xml: str, base_dir: Path, package_dirs: Sequence[str | Path]) -> None:
    """Raise `MeshNotFoundError` naming the paths tried for the first mesh that does not resolve."""
    root = ET.fromstring(urdf_xml)
    for mesh in root.iter("mesh"):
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
                f"mesh '{filename}' cannot be resolved; tried: {tried}. Pass package_dirs=[folder "
                "that holds the package] (or set ROS_PACKAGE_PATH), or load_geometry=False if you "
                "do not need the viewer",
                value=filename,
            )


def continuous_as_revolute(xml: str) -> tuple[str, list[str]]:
    """URDF `continuous` joints as `revolute` ones (one coordinate; Pinocchio would make a
    continuous joint a two-coordinate (cos, sin) joint), with no position limits. Returns the
    new text and the names of the joints changed; the limits are set to +-inf after parsing."""
    root = ET.fromstring(xml)
    changed = []
    for joint in root.iter("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
        limit.set("lower", "-1")  # placeholders for the parser, replaced by -inf / +inf
        limit.set("upper", "1")
        changed.append(str(joint.get("name")))
    if not changed:
        return xml, []
    return ET.tostring(root, encoding="unicode"), changed


def _model_from_xml(xml: str, source: str, base_dir: Path, package_dirs, load_geometry: bool):
    try:
        ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ModelError(f"{source} is not well-formed XML ({exc}); fix the URDF") from exc
    xml, continuous = continuous_as_revolute(xml)
    try:
        model = pin.buildModelFromXML(xml)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError on bad URDF content
        raise ModelError(f"{source} is not a valid URDF: {exc}") from exc
    if continuous:
        lower, upper = model.lowerPositionLimit, model.upperPositionLimit
        for joint_name in continuous:
            index = model.joints[model.getJointId(joint_name)].idx_q
            lower[index], upper[index] = -np.inf, np.inf
        model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    visual = None
    if load_geometry:
        check_meshes(xml, base_dir, package_dirs)
        dirs = [str(d) for d in _mesh_search_dirs(package_dirs)] + [str(base_dir)]
        visual = pin.buildGeomFromUrdfString(model, xml, pin.GeometryType.VISUAL, package_dirs=dirs)
    return model, visual


def _reduce(model, visual, joints, locked_joints, locked_configuration, source):
    """Lock `locked_joints` (or every joint not in `joints`) at the neutral configuration,
    overridden by `locked_configuration`."""
    names = [n for n in model.names][1:]
    if joints is not None:
        unknown = [j for j in joints if j not in names]
        if unknown:
            raise ModelError(f"{source}: joints {unknown} do not exist; joints are {names}", joint=unknown[0])
        locked = [n for n in names if n not in set(joints)]
    else:
        locked = list(locked_joints)
    if not locked:
        return model, visual
    ids = []
    for joint in locked:
        if not model.existJointName(joint):
            raise ModelError(f"{source}: cannot lock joint '{joint}': no such joint; joints are {names}", joint=joint)
        ids.append(model.getJointId(joint))
    q_ref = pin.neutral(model)
    for joint, value in (locked_configuration or {}).items():
        if not model.existJointName(joint):
            raise ModelError(f"{source}: locked_configuration names joint '{joint}', which does not exist; joints are {names}",
                             joint=joint)
        q_ref[model.joints[model.getJointId(joint)].idx_q] = float(value)
    if visual is None:
        return pin.buildReducedModel(model, ids, q_ref), None
    reduced, (reduced_visual,) = pin.buildReducedModel(model, [visual], ids, q_ref)
    return reduced, reduced_visual
