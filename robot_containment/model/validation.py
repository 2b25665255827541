"""Validating arm models: the URDF text before Pinocchio parses it, and the built `pin.Model`.

Pinocchio (through urdfdom) accepts many physically invalid models without a word: a mass of
"nan" or "abc" becomes 0, a negative mass or an indefinite inertia is kept, a zero joint axis
gives a degenerate joint, `<mimic>` is ignored, a model without a movable joint is built (and
later crashes the interpreter), and a link with two parents or a closed loop gives a generic
error. This module refuses all of these with a `ModelError` that names the link or the joint,
the attribute and the fix. Two layers:

1. `UrdfDocument.parse` reads the XML (only the elements urdfdom reads: `<robot>`'s direct
   `<link>`, `<joint>` and `<material>` children) and checks the syntax of every number,
   the names, the joint types and the tree (one root, one parent per link, no loop).
   `UrdfDocument.check` then checks the physics of the selection of joints the controller
   keeps (`JointSelection`): masses and inertias of the links that move, joint axes, limits,
   efforts, mimic joints, and that a movable joint is left.
2. `validate_model` checks a built (reduced) `pin.Model`: one-coordinate joints only, finite
   placements, body masses and inertias, limits, efforts, armature, and a joint-space
   inertia matrix M that is not singular (at two generic configurations).

What "moving" means: a link moves when a kept (not locked) joint lies between it and the root.
Links that never move (fixed to the base, or behind locked joints only) never enter M or G, so
only the syntax of their numbers is checked (TIAGo's antennas, fixed to its base, have an
inertia that violates the triangle inequality; that must not stop its arm from loading).
Point-mass links (mass > 0, zero inertia, e.g. force-torque sensor frames of TALOS, TIAGo and
Baxter) are physically valid limits, so a link's inertia must be positive *semi*-definite;
whether the resulting M is positive definite is then checked on the built model. ::

    document = UrdfDocument.parse(xml_text, "arm.urdf")
    selection = select_joints(document.movable_joint_names, joints=None, locked_joints=["finger"], source="arm.urdf")
    document.check(selection)
    ...
    validate_model(reduced_model, "arm.urdf")
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ModelError

# A URDF number as urdfdom reads it (no nan, inf, hex or Python-only forms such as '1_0').
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
# Relative tolerance for the inertia checks: URDF files print inertias with 6-8 digits, and a
# slender rod sits exactly on the triangle inequality's boundary.
INERTIA_RTOL = 1e-6
# M counts as singular when its smallest eigenvalue is below this fraction of its largest.
SINGULAR_M_RTOL = 1e-12

URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
# How Pinocchio calls the URDF joint types that the controller cannot handle.
PINOCCHIO_TYPE_OF = {"floating": "JointModelFreeFlyer", "planar": "JointModelPlanar"}
# Pinocchio joints with one coordinate (nq == nv == 1) the controller handles.
ONE_COORDINATE_JOINTS = (
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
)


# ------------------------------------------------------------------------ data
@dataclass(frozen=True)
class UrdfInertial:
    """A link's `<inertial>`: mass [kg] and rotational inertia [kg m^2] about the centre of mass."""

    mass: float
    inertia: np.ndarray  # 3x3, symmetric by construction (URDF gives the 6 upper entries)


@dataclass(frozen=True)
class UrdfLink:
    """A URDF `<link>` (only what the physics checks need)."""

    name: str
    inertial: UrdfInertial | None


@dataclass(frozen=True)
class UrdfJoint:
    """A URDF `<joint>`.

    Attributes:
        name, type, parent, child: As in the URDF.
        axis: The joint axis (URDF default (1, 0, 0)).
        has_limit: Whether a `<limit>` element is present.
        lower, upper: Position limits [rad or m] (URDF default 0), None without `<limit>`.
        effort: Effort limit [N m or N], None without `<limit>`.
        mimic: The joint this one mimics, or None.
    """

    name: str
    type: str
    parent: str
    child: str
    axis: np.ndarray
    has_limit: bool
    lower: float | None
    upper: float | None
    effort: float | None
    mimic: str | None

    @property
    def movable(self) -> bool:
        """Whether the joint has coordinates (every type but 'fixed')."""
        return self.type != "fixed"


@dataclass(frozen=True)
class JointSelection:
    """Which movable joints the controller keeps and which are locked.

    Attributes:
        kept: Names of the kept joints (in the model's order once built).
        locked: Names of the locked joints.
        all_joints: Every movable joint of the full model, for messages.
    """

    kept: tuple[str, ...]
    locked: tuple[str, ...]
    all_joints: tuple[str, ...] = field(default=())


# --------------------------------------------------------------------- helpers
def _error(source: str, text: str, *, joint: str | None = None, value: Any = None, **data: Any) -> ModelError:
    return ModelError(f"{source}: {text}", joint=joint, value=value, **data)


def _xacro_hint(text: str) -> str:
    if "${" in text or "$(" in text:
        return " (this is a xacro expression: expand the file first, e.g. `xacro arm.urdf.xacro > arm.urdf`)"
    return ""


def parse_number(text: str | None, where: str, source: str, *, joint: str | None = None, **data: Any) -> float:
    """A finite URDF number from an attribute's text.

    Args:
        text: The attribute value.
        where: What it is, for the message (e.g. "link 'l1': <mass value>").
        source: The model's source, for the message.
        joint: The joint or link concerned (the error's `joint=`).
        **data: Further error data (link=, attribute=).

    Returns:
        The number.

    Raises:
        ModelError: The text is not a number, or is NaN or infinite.
    """
    if text is None:
        raise _error(source, f"{where} is missing; write a finite decimal number such as \"0.5\"", joint=joint, **data)
    stripped = text.strip()
    if not _NUMBER.fullmatch(stripped):
        raise _error(source, f"{where} = {text!r} is not a number; write a finite decimal number such as \"0.5\""
                     f"{_xacro_hint(text)}", joint=joint, value=text, **data)
    number = float(stripped)
    if not math.isfinite(number):
        raise _error(source, f"{where} = {text!r} is not finite; write a finite number", joint=joint, value=text,
                     **data)
    return number


def parse_vector(text: str | None, size: int, where: str, source: str, *, joint: str | None = None,
                 **data: Any) -> np.ndarray:
    """`size` finite numbers separated by spaces (a URDF vector attribute such as xyz or rpy).

    Raises:
        ModelError: Wrong count, or an entry that is not a finite number.
    """
    if text is None:
        raise _error(source, f"{where} is missing; write {size} numbers separated by spaces", joint=joint, **data)
    parts = text.split()
    if len(parts) != size:
        raise _error(source, f"{where} = {text!r} needs {size} numbers separated by spaces", joint=joint,
                     value=text, **data)
    for part in parts:
        if not _NUMBER.fullmatch(part) or not math.isfinite(float(part)):
            raise _error(source, f"{where} = {text!r}: {part!r} is not a finite number; write {size} finite decimal "
                         f"numbers separated by spaces{_xacro_hint(text)}", joint=joint, value=text, **data)
    return np.array([float(p) for p in parts])


def _optional_number(element: ET.Element | None, attribute: str, default: float | None, where: str, source: str,
                     **data: Any) -> float | None:
    if element is None or element.get(attribute) is None:
        return default
    return parse_number(element.get(attribute), f"{where} <{element.tag} {attribute}>", source, attribute=attribute,
                        **data)


def _required_name(element: ET.Element, what: str, source: str) -> str:
    name = element.get("name")
    if name is None or not name.strip():
        raise _error(source, f"a <{what}> has no name attribute; give every {what} a unique name", value=name)
    return name


def _check_origin(parent: ET.Element, where: str, source: str, **data: Any) -> None:
    origin = parent.find("origin")
    if origin is None:
        return
    for attribute in ("xyz", "rpy"):
        if origin.get(attribute) is not None:
            parse_vector(origin.get(attribute), 3, f"{where} <origin {attribute}>", source, attribute=attribute, **data)


def _check_geometry(link: ET.Element, name: str, source: str) -> None:
    """The numbers of a link's visual and collision shapes (urdfdom reads both)."""
    for kind in ("visual", "collision"):
        for element in link.findall(kind):
            where = f"link '{name}' <{kind}>"
            _check_origin(element, where, source, joint=name, link=name)
            geometry = element.find("geometry")
            shapes = [] if geometry is None else [c for c in geometry if c.tag in ("box", "cylinder", "sphere", "mesh")]
            if not shapes:
                raise _error(source, f"{where} has no <geometry> with a <box>, <cylinder>, <sphere> or <mesh>; add "
                             "one or delete the element", joint=name, link=name)
            shape = shapes[0]
            sizes: list[tuple[str, int]] = {"box": [("size", 3)], "cylinder": [("radius", 1), ("length", 1)],
                                             "sphere": [("radius", 1)], "mesh": []}[shape.tag]
            for attribute, count in sizes:
                values = parse_vector(shape.get(attribute), count, f"{where} <{shape.tag} {attribute}>", source,
                                      joint=name, link=name, attribute=attribute)
                if np.any(values < 0):
                    raise _error(source, f"{where} <{shape.tag} {attribute}> = {shape.get(attribute)!r} is negative; "
                                 "sizes are lengths [m] >= 0", joint=name, value=shape.get(attribute), link=name,
                                 attribute=attribute)
            if shape.tag == "mesh":
                if not (shape.get("filename") or "").strip():
                    raise _error(source, f"{where} <mesh> has no filename; give the mesh file", joint=name, link=name)
                if shape.get("scale") is not None:
                    parse_vector(shape.get("scale"), 3, f"{where} <mesh scale>", source, joint=name, link=name,
                                 attribute="scale")
            material = element.find("material")
            color = None if material is None else material.find("color")
            if color is not None:
                parse_vector(color.get("rgba"), 4, f"{where} <color rgba>", source, joint=name, link=name,
                             attribute="rgba")


def _read_inertial(link: ET.Element, name: str, source: str) -> UrdfInertial | None:
    inertial = link.find("inertial")
    if inertial is None:
        return None
    where = f"link '{name}' <inertial>"
    _check_origin(inertial, where, source, joint=name, link=name)
    mass_element = inertial.find("mass")
    if mass_element is None:
        raise _error(source, f"{where} has no <mass value=...>; give the link's mass [kg] (or delete the <inertial> "
                     "of a massless link)", joint=name, link=name, attribute="mass")
    mass = parse_number(mass_element.get("value"), f"link '{name}': <mass value>", source, joint=name, link=name,
                        attribute="mass value")
    inertia_element = inertial.find("inertia")
    if inertia_element is None:
        raise _error(source, f"{where} has no <inertia ixx= ixy= ixz= iyy= iyz= izz=>; give the link's rotational "
                     "inertia [kg m^2] about its centre of mass", joint=name, link=name, attribute="inertia")
    entries = {}
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        if inertia_element.get(key) is None:
            raise _error(source, f"{where} <inertia> has no {key} attribute; give all six entries ixx ixy ixz iyy "
                         "iyz izz [kg m^2]", joint=name, link=name, attribute=key)
        entries[key] = parse_number(inertia_element.get(key), f"link '{name}': <inertia {key}>", source, joint=name,
                                    link=name, attribute=key)
    e = entries
    inertia = np.array([[e["ixx"], e["ixy"], e["ixz"]], [e["ixy"], e["iyy"], e["iyz"]], [e["ixz"], e["iyz"], e["izz"]]])
    return UrdfInertial(mass, inertia)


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


def _reaches(joints: Mapping[str, UrdfJoint], start: str, target: str, *, skip: str) -> bool:
    """Whether `target` is `start` or comes after it, following every joint but `skip`."""
    children: dict[str, list[str]] = {}
    for joint in joints.values():
        if joint.name != skip:
            children.setdefault(joint.parent, []).append(joint.child)
    seen, stack = set(), [start]
    while stack:
        link = stack.pop()
        if link == target:
            return True
        if link not in seen:
            seen.add(link)
            stack.extend(children.get(link, []))
    return False


# ------------------------------------------------------------------ document
class UrdfDocument:
    """The kinematic tree of a URDF, read and checked before Pinocchio parses the text.

    Attributes:
        source: Where the text came from (for messages).
        robot_name: The `<robot name>`.
        links: Links by name, in document order.
        joints: Joints by name, in document order.
        root: The root link.
        parent_joint: For each non-root link, the joint whose child it is.
    """

    def __init__(self, source: str, robot_name: str, links: dict[str, UrdfLink], joints: dict[str, UrdfJoint],
                 root: str, parent_joint: dict[str, str]) -> None:
        self.source = source
        self.robot_name = robot_name
        self.links = links
        self.joints = joints
        self.root = root
        self.parent_joint = parent_joint

    # ........................................................ reading
    @classmethod
    def parse(cls, xml: str | ET.Element, source: str) -> UrdfDocument:
        """Read a URDF and check its syntax and its tree.

        Args:
            xml: The URDF text, or its parsed root element.
            source: Where it came from, for messages.

        Returns:
            The document.

        Raises:
            ModelError: Not well-formed XML, no `<robot>` root, a missing or duplicate name, a
                number that is not a finite number, an unknown joint type, a joint naming a
                link that does not exist, several root links, a link with two parents, or a
                closed loop.
        """
        if isinstance(xml, ET.Element):
            root_element = xml
        else:
            try:
                root_element = ET.fromstring(xml)
            except ET.ParseError as exc:
                raise _error(source, f"is not well-formed XML ({exc}); fix the URDF", value=str(exc)) from exc
        document_source, source = source, f"{source} is not a valid URDF"  # prefix of every message below
        if root_element.tag != "robot":
            kind = {"mujoco": " (this looks like a MuJoCo MJCF file)", "sdf": " (this looks like an SDF file)"}.get(
                root_element.tag, "")
            raise _error(source, f"the XML root element is <{root_element.tag}>, not <robot>{kind}; a URDF is "
                         "<robot name=...> with <link> and <joint> elements", value=root_element.tag)
        robot_name = root_element.get("name")
        if robot_name is None or not robot_name.strip():
            raise _error(source, "<robot> has no name attribute; write <robot name=\"my_arm\">")
        for material in root_element.findall("material"):
            _required_name(material, "material", source)
            color = material.find("color")
            if color is not None:
                parse_vector(color.get("rgba"), 4, f"<material '{material.get('name')}'> <color rgba>", source,
                             attribute="rgba")
        links = cls._read_links(root_element, source)
        joints = cls._read_joints(root_element, links, source)
        root, parent_joint = cls._check_tree(links, joints, source)
        return cls(document_source, robot_name, links, joints, root, parent_joint)

    @staticmethod
    def _read_links(root_element: ET.Element, source: str) -> dict[str, UrdfLink]:
        links: dict[str, UrdfLink] = {}
        for element in root_element.findall("link"):
            name = _required_name(element, "link", source)
            if name in links:
                raise _error(source, f"link '{name}' is defined twice; link names must be unique", joint=name,
                             value=name, link=name)
            _check_geometry(element, name, source)
            links[name] = UrdfLink(name, _read_inertial(element, name, source))
        if not links:
            raise _error(source, "has no <link>; a URDF needs at least a base link and a moving link joined by a "
                         "movable joint")
        return links

    @staticmethod
    def _read_joints(root_element: ET.Element, links: Mapping[str, UrdfLink], source: str) -> dict[str, UrdfJoint]:
        joints: dict[str, UrdfJoint] = {}
        names = [str(e.get("name")) for e in root_element.findall("joint") if e.get("type") != "fixed"]
        for element in root_element.findall("joint"):
            name = _required_name(element, "joint", source)
            if name in joints:
                raise _error(source, f"joint '{name}' is defined twice; joint names must be unique", joint=name,
                             value=name)
            kind = element.get("type")
            if kind not in URDF_JOINT_TYPES:
                raise _error(source, f"joint '{name}' has type {kind!r}, which URDF does not know; use one of "
                             f"{list(URDF_JOINT_TYPES)}", joint=name, value=kind, attribute="type")
            ends = {}
            for end in ("parent", "child"):
                end_element = element.find(end)
                link = None if end_element is None else end_element.get("link")
                if link is None:
                    raise _error(source, f"joint '{name}' has no <{end} link=...>; name the {end} link", joint=name)
                if link not in links:
                    raise _error(source, f"joint '{name}': {end} link '{link}' does not exist; links are "
                                 f"{list(links)}", joint=name, value=link, link=link)
                ends[end] = link
            where = f"joint '{name}'"
            _check_origin(element, where, source, joint=name)
            axis_element = element.find("axis")
            axis = np.array([1.0, 0.0, 0.0])
            if axis_element is not None and axis_element.get("xyz") is not None:
                axis = parse_vector(axis_element.get("xyz"), 3, f"{where} <axis xyz>", source, joint=name,
                                    attribute="axis")
            limit = element.find("limit")
            lower = upper = effort = None
            if limit is not None:
                for attribute in ("effort", "velocity"):
                    if limit.get(attribute) is None:
                        unit = ("N m for a revolute joint, N for a prismatic one" if attribute == "effort"
                                else "rad/s or m/s")
                        raise _error(source, f"{where} <limit> has no {attribute} attribute, which URDF requires; "
                                     f"add {attribute}=\"...\" ({unit}); joints are {names}", joint=name,
                                     attribute=attribute)
                lower = _optional_number(limit, "lower", 0.0, where, source, joint=name)
                upper = _optional_number(limit, "upper", 0.0, where, source, joint=name)
                effort = _optional_number(limit, "effort", None, where, source, joint=name)
                _optional_number(limit, "velocity", None, where, source, joint=name)
            elif kind in ("revolute", "prismatic"):
                raise _error(source, f"{where} is {kind} but has no <limit>, which URDF requires; add <limit "
                             "lower=... upper=... effort=... velocity=.../> (or make an unbounded revolute joint "
                             f"'continuous'); joints are {names}", joint=name, attribute="limit")
            dynamics = element.find("dynamics")
            for attribute in ("damping", "friction"):
                _optional_number(dynamics, attribute, None, where, source, joint=name)
            mimic = element.find("mimic")
            mimicked = None
            if mimic is not None:
                mimicked = mimic.get("joint") or "?"
                for attribute in ("multiplier", "offset"):
                    _optional_number(mimic, attribute, None, where, source, joint=name)
            joints[name] = UrdfJoint(name, kind, ends["parent"], ends["child"], axis, limit is not None, lower, upper,
                                     effort, mimicked)
        return joints

    @staticmethod
    def _check_tree(links: Mapping[str, UrdfLink], joints: Mapping[str, UrdfJoint],
                    source: str) -> tuple[str, dict[str, str]]:
        parent_joint: dict[str, str] = {}
        for joint in joints.values():
            if joint.parent == joint.child:
                raise _error(source, f"joint '{joint.name}' joins link '{joint.child}' to itself; a joint needs two "
                             "different links", joint=joint.name, value=joint.child, link=joint.child)
            if joint.child in parent_joint:
                first = joints[parent_joint[joint.child]]
                if _reaches(joints, joint.child, joint.parent, skip=joint.name):
                    raise _error(source, f"joint '{joint.name}' closes a loop: its parent '{joint.parent}' comes after "
                                 f"its child '{joint.child}' in the tree, and '{joint.child}' already has the parent "
                                 f"joint '{first.name}'. A URDF is a tree: closed chains cannot be modelled; remove "
                                 f"joint '{joint.name}' (and close the chain in your own code if you need it)",
                                 joint=joint.name, value=joint.child, link=joint.child)
                raise _error(source, f"link '{joint.child}' has two parents: joint '{first.name}' (from "
                             f"'{first.parent}') and joint '{joint.name}' (from '{joint.parent}'); a URDF is a tree, "
                             "so each link has one parent joint: remove one of the two joints", joint=joint.child,
                             value=joint.name, link=joint.child)
            parent_joint[joint.child] = joint.name
        roots = [name for name in links if name not in parent_joint]
        if len(roots) > 1:
            raise _error(source, f"links {roots} have no parent joint: a URDF has exactly one root link; attach "
                         f"the others with a joint (e.g. a fixed joint from '{roots[0]}')", joint=roots[1],
                         value=roots, link=roots[1])
        children: dict[str, list[str]] = {}
        for joint in joints.values():
            children.setdefault(joint.parent, []).append(joint.child)
        reached = set()
        stack = list(roots)
        while stack:
            link = stack.pop()
            reached.add(link)
            stack.extend(c for c in children.get(link, []) if c not in reached)
        loop = [name for name in links if name not in reached]
        if loop:
            chain = " -> ".join(f"{joints[parent_joint[n]].parent} [{parent_joint[n]}]" for n in loop)
            raise _error(source, f"links {loop} form a closed loop ({chain} -> ...): a URDF is a tree without loops; "
                         "remove one joint of the loop", joint=loop[0], value=loop, link=loop[0])
        return roots[0], parent_joint

    # ....................................................... queries
    @property
    def movable_joint_names(self) -> list[str]:
        """Names of the joints that have coordinates (every type but 'fixed'), in Pinocchio's
        order (`tree_order`)."""
        return [j for j in self.tree_order() if self.joints[j].movable]

    def tree_order(self) -> list[str]:
        """All joint names in the order Pinocchio builds them: depth first from the root, the
        children of a link ordered by joint name (urdfdom keeps its joints in a sorted map)."""
        by_parent: dict[str, list[UrdfJoint]] = {}
        for joint in self.joints.values():
            by_parent.setdefault(joint.parent, []).append(joint)
        order: list[str] = []
        stack = [self.root]
        while stack:
            link = stack.pop()
            children = sorted(by_parent.get(link, []), key=lambda j: j.name.encode("utf-8"))
            for joint in reversed(children):  # the first child is visited first
                stack.append(joint.child)
            if link != self.root:
                order.append(self.parent_joint[link])
        return order

    def children(self, link: str) -> list[str]:
        """Links whose parent is `link`."""
        return [j.child for j in self.joints.values() if j.parent == link]

    def subtree(self, link: str) -> list[str]:
        """`link` and every link after it."""
        out, stack = [], [link]
        while stack:
            current = stack.pop()
            out.append(current)
            stack.extend(self.children(current))
        return out

    def moving_links(self, kept: Iterable[str]) -> set[str]:
        """Links with a kept joint between them and the root."""
        kept = set(kept)
        moving: set[str] = set()
        for name in kept:
            moving.update(self.subtree(self.joints[name].child))
        return moving

    # ......................................................... physics
    def check(self, selection: JointSelection) -> None:
        """Check the physics of the model the controller will see with this selection.

        Args:
            selection: The kept and locked joints (names of this document's movable joints; a
                floating root joint that Pinocchio adds may be listed too and is ignored here).

        Raises:
            ModelError: No movable joint left; a joint with a zero axis, lower > upper or a negative
                effort; a kept joint that is floating or planar, mimics another one or has
                lower = upper; a moving link with a negative mass or an unphysical inertia; a kept
                joint that moves no mass.
        """
        source, names = self.source, self.movable_joint_names
        kept = [j for j in selection.kept if j in self.joints]
        if not selection.kept:
            raise _no_movable_joint(source, names, selection)
        for joint in self.joints.values():
            if not joint.movable:
                continue
            if joint.type in ("revolute", "prismatic", "planar") and np.linalg.norm(joint.axis) < 1e-12:
                raise _error(source, f"joint '{joint.name}' has the zero axis '0 0 0'; give a non-zero <axis xyz> "
                             f"(e.g. \"0 0 1\"); joints are {names}", joint=joint.name, value=joint.axis.tolist(),
                             attribute="axis")
            if joint.has_limit and joint.effort is not None and joint.effort < 0:
                raise _error(source, f"joint '{joint.name}' has a negative effort limit {joint.effort:g}; effort is "
                             f"the largest |torque| [N m] (or force [N]) and must be >= 0; joints are {names}",
                             joint=joint.name, value=joint.effort, attribute="effort")
            lower, upper = joint.lower, joint.upper
            if joint.type in ("revolute", "prismatic") and lower is not None and upper is not None and lower > upper:
                raise _error(source, f"joint '{joint.name}' has lower limit {joint.lower:g} > upper limit "
                             f"{joint.upper:g}; swap them; joints are {names}", joint=joint.name,
                             value=(joint.lower, joint.upper), attribute="limit")
        for name in kept:
            joint = self.joints[name]
            if joint.type in PINOCCHIO_TYPE_OF:
                raise unsupported_joint_error(source, name, PINOCCHIO_TYPE_OF[joint.type], names)
            if joint.mimic is not None:
                raise _error(source, f"joint '{name}' mimics joint '{joint.mimic}' (<mimic>), which Pinocchio ignores: "
                             f"it would move as an independent joint. Lock it (locked_joints=['{name}'], or leave it "
                             "out of joints=[...]), or model the coupling another way (e.g. one joint and a "
                             f"transmission in your own code); joints are {names}", joint=name, value=joint.mimic,
                             attribute="mimic")
            if joint.type in ("revolute", "prismatic") and joint.lower == joint.upper:
                raise _error(source, f"joint '{name}' has lower = upper = {joint.lower:g}, so it cannot move (URDF "
                             "defaults both to 0 when <limit> omits them); give its real limits, make an unbounded "
                             f"revolute joint 'continuous', or lock it (locked_joints=['{name}']); joints are {names}",
                             joint=name, value=(joint.lower, joint.upper), attribute="limit")
        moving = self.moving_links(kept)
        for link_name in (n for n in self.links if n in moving):  # document order: the same error every run
            inertial = self.links[link_name].inertial
            if inertial is None:
                continue
            if inertial.mass < 0:
                raise _error(source, f"link '{link_name}' has mass {inertial.mass:g} kg < 0; masses are >= 0 "
                             "(write the link's real mass, or delete its <inertial> if it is a massless frame)",
                             joint=link_name, value=inertial.mass, link=link_name, attribute="mass value")
            problem = inertia_problem(inertial.inertia)
            if problem:
                raise _error(source, f"link '{link_name}': its <inertia> {problem}; give the link's rotational "
                             "inertia [kg m^2] about its centre of mass (positive principal moments with "
                             "I1 + I2 >= I3)", joint=link_name, value=inertial.inertia.tolist(), link=link_name,
                             attribute="inertia")
        order = [j for j in self.tree_order() if j in set(kept)]
        for name in reversed(order):  # the deepest joint first: giving its link a mass may fix the others
            child = self.joints[name].child
            carried = self.subtree(child)
            if all((inertial := self.links[n].inertial) is None or inertial.mass == 0 for n in carried):
                raise _error(source, f"joint '{name}' moves no mass: the links it moves ({carried}) have no <inertial> "
                             "(or mass 0), so the joint-space inertia matrix M would be singular. Give link "
                             f"'{child}' an <inertial> with mass > 0, or lock the joint (locked_joints=['{name}']); "
                             f"joints are {names}", joint=child, value=name, link=child)


def _no_movable_joint(source: str, names: Sequence[str], selection: JointSelection) -> ModelError:
    if not names:
        return _error(source, "has no movable joint (only fixed joints or a single link), so there is nothing to "
                      "control; a controllable arm needs at least one revolute, continuous or prismatic joint")
    return _error(source, f"no movable joint is left after locking {list(selection.locked)}; keep at least one "
                  f"(joints=[...] with names among {list(names)})", value=list(selection.locked))


def unsupported_joint_error(source: str, joint: str, kind: str, names: Sequence[str]) -> ModelError:
    """The error for a kept joint of a type the controller cannot handle, with the fix.

    Args:
        source: The model's source, for the message.
        joint: The joint's name.
        kind: Its Pinocchio type (`shortname()`, e.g. "JointModelFreeFlyer").
        names: Every movable joint of the model, for the message.

    Returns:
        The `ModelError` (to raise).
    """
    others = [n for n in names if n != joint]
    if not others:
        example = "joints=[...]"
    elif len(others) <= 8:
        example = f"joints={others}"
    else:
        example = "joints=[" + ", ".join(repr(n) for n in others[:3]) + ", ...]"
    if kind == "JointModelFreeFlyer":
        text = (f"joint '{joint}' is of type {kind}, which the controller cannot handle: it is a floating base, and "
                "the controller needs a fixed base. Keep only the arm's joints with "
                f"{example} (every other joint, the base included, is then locked), or lock the base with "
                f"locked_joints=['{joint}'] (held at locked_configuration={{'{joint}': [x, y, z, qx, qy, qz, qw]}}, "
                f"default the identity); joints are {list(names)}")
    elif "Unbounded" in kind or kind.startswith("JointModelRUB"):
        text = (f"joint '{joint}' is of type {kind}, which the controller cannot handle: Pinocchio's continuous joint "
                "has two coordinates (cos, sin). Load the URDF file or text with Robot.load / load_model, which "
                "makes URDF 'continuous' joints one-coordinate revolute joints without limits, or lock it with "
                f"locked_joints=['{joint}']; joints are {list(names)}")
    else:
        text = (f"joint '{joint}' is of type {kind}, which the controller cannot handle (it needs joints with one "
                f"coordinate: revolute, continuous or prismatic); lock it with locked_joints=['{joint}'] or keep "
                f"only the arm's joints with {example}; joints are {list(names)}")
    return _error(source, text, joint=joint, value=kind)


# ----------------------------------------------------------------- selection
def select_joints(names: Sequence[str], joints: Collection[str] | None, locked_joints: Sequence[str], source: str,
                  *, fixed: Sequence[str] = ()) -> JointSelection:
    """Resolve `joints=[...]` / `locked_joints=[...]` against a model's movable joints.

    Args:
        names: The model's movable joints (a floating root joint included).
        joints: Keep exactly these (lock every other one), or None.
        locked_joints: Lock these (used when `joints` is None).
        source: For messages.
        fixed: Names of fixed joints (for a clearer message when one is named).

    Returns:
        The selection.

    Raises:
        ModelError: A name is not a string, unknown, a fixed joint, or listed twice; `joints`
            and `locked_joints` are both given; a single string instead of a list.
    """
    for label, value in (("joints", joints), ("locked_joints", locked_joints)):
        if isinstance(value, (str, bytes)):
            raise _error(source, f"{label} must be a list of joint names, not the string {value!r}; write "
                         f"{label}=[{value!r}]; joints are {list(names)}", value=value, key=label)
        if value is not None:
            try:
                items = list(value)
            except TypeError:
                raise _error(source, f"{label} must be a list of joint names, not {value!r}; joints are "
                             f"{list(names)}", value=value, key=label) from None
            for item in items:
                if not isinstance(item, str):
                    raise _error(source, f"{label} holds {item!r}, which is not a joint name (a string); joints are "
                                 f"{list(names)}", value=item, key=label)
                if item not in names:
                    what = "it is a fixed joint (nothing to move)" if item in fixed else "no such joint"
                    verb = "cannot lock" if label == "locked_joints" else "cannot keep"
                    raise _error(source, f"{verb} joint '{item}' ({label}=[...]): {what}; joints are {list(names)}",
                                 joint=item, value=item, key=label)
            duplicates = sorted({i for i in items if items.count(i) > 1})
            if duplicates:
                raise _error(source, f"{label} lists {duplicates} more than once; name each joint once; joints are "
                             f"{list(names)}", joint=duplicates[0], value=duplicates, key=label)
    if joints is not None and list(locked_joints):
        raise _error(source, "give either joints=[...] (keep these, lock the rest) or locked_joints=[...], not both; "
                     f"joints are {list(names)}", value=(list(joints), list(locked_joints)), key="locked_joints")
    if joints is not None:
        keep = set(joints)
        return JointSelection(tuple(n for n in names if n in keep), tuple(n for n in names if n not in keep),
                              tuple(names))
    lock = set(locked_joints)
    return JointSelection(tuple(n for n in names if n not in lock), tuple(n for n in names if n in lock), tuple(names))


# -------------------------------------------------------------- pin.Model
def _body_link(model: pin.Model, joint_id: int) -> str:
    """The name of the (first) link Pinocchio attached to a joint, for messages."""
    for frame in model.frames:
        if frame.parentJoint == joint_id and frame.type == pin.FrameType.BODY:
            return frame.name
    return model.names[joint_id]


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
            a negative or NaN effort; a joint that moves no mass; M singular at two generic
            configurations.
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
    subtree_mass = np.zeros(model.njoints)
    for j in range(1, model.njoints):
        body, link = model.inertias[j], _body_link(model, j)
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
            link = _body_link(model, j)
            raise fail(f"joint '{joint}' moves no mass (link '{link}' and everything after it are massless), so M "
                       f"is singular; give '{link}' an <inertial> with mass > 0, or lock the joint "
                       f"(locked_joints=['{joint}']); joints are {names}", joint=joint, link=link)
    _check_mass_matrix(model, source, name, names)


def _check_mass_matrix(model: pin.Model, source: str, name: str | None, names: list[str]) -> None:
    """Refuse a model whose M is singular at two generic configurations (a singularity that
    holds at generic configurations holds everywhere: det M(q) is analytic in q)."""
    data = model.createData()
    worst = None
    for q in generic_configurations(model):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        if not np.all(np.isfinite(M)):
            raise ModelError(f"{source}: the joint-space inertia matrix M has non-finite entries at q = {q}; check "
                             "the masses, inertias and origins", robot=name)
        moments, vectors = np.linalg.eigh(M)
        if moments[0] > SINGULAR_M_RTOL * max(moments[-1], 1e-300):
            return
        worst = (q, moments, vectors[:, 0])
    assert worst is not None
    q, moments, vector = worst
    j = int(np.argmax(np.abs(vector)))
    joint = names[j]
    raise ModelError(
        f"{source}: the joint-space inertia matrix M is singular (eigenvalues {np.array2string(moments, precision=3)}) "
        f"at generic configurations: joint '{joint}' moves no inertia about its axis (e.g. a point mass on the axis, "
        f"or massless links). Give the links it moves a rotational inertia, or lock it (locked_joints=['{joint}']); "
        f"joints are {names}", robot=name, joint=joint, value=moments.tolist())


# ----------------------------------------------------------- base placement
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
