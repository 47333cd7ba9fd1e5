"""Checks of URDF text before Pinocchio's parser sees it: :func:`check_urdf_text`.

Pinocchio's parser may crash, hang or build a wrong model on malformed input; these checks
reject such a document with a :class:`~nvc_pin.exceptions.URDFError` that says what is wrong
and where (the element and its name):

* the document: well-formed XML with a ``<robot>`` root and at least one ``<link>``;
* the tree: every joint has a name, a ``<parent>`` and a ``<child>`` that are known links, of a
  known type; no link has two parents; one root; link and joint names are unique;
* the numbers: masses finite and >= 0 [kg], inertias positive semi-definite [kg m^2], origins
  of 3 finite numbers (``xyz`` [m], ``rpy`` [rad]), joint axes nonzero, limits finite.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from ..exceptions import URDFError

#: joint types the URDF format defines
JOINT_TYPES = frozenset({"revolute", "continuous", "prismatic", "fixed", "floating", "planar"})


def check_urdf_text(text: str, source: str) -> None:
    """Reject what Pinocchio's parser would choke on, before it sees it.

    Args:
        text: the URDF document.
        source: where it comes from (a path or ``"<string>"``), for the messages.

    Raises:
        URDFError: the first problem found (see the module for the list of checks).
    """
    root = _parse(text, source)
    _check_tree(root, source)
    _check_unique(root, "link", source)
    _check_unique(root, "joint", source)
    for link in root.findall("link"):
        _check_inertial(link, source)
    for joint in root.findall("joint"):
        _check_joint_values(joint, source)


def _parse(text: str, source: str) -> ET.Element:
    """The ``<robot>`` root element of ``text``."""
    if not isinstance(text, str) or not text.strip():
        raise URDFError(source, "empty document")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(source, f"malformed XML: {exc}") from None
    if root.tag != "robot":
        raise URDFError(source, f"the root element is <{root.tag}>, expected <robot>")
    return root


def _check_tree(root: ET.Element, source: str) -> None:
    """Joints between known links, of known types, that make the links one tree."""
    links = {link.get("name") for link in root.findall("link")}
    if not links:
        raise URDFError(source, "no <link> element")
    children = set()
    for joint in root.findall("joint"):
        jname = joint.get("name")
        parent, child = joint.find("parent"), joint.find("child")
        if jname is None or parent is None or child is None:
            raise URDFError(source, f"joint {jname!r} lacks a name, <parent> or <child>")
        for end in (parent.get("link"), child.get("link")):
            if end not in links:
                raise URDFError(source, f"joint {jname!r} refers to unknown link {end!r}")
        if child.get("link") in children:
            raise URDFError(source, f"link {child.get('link')!r} has two parents")
        children.add(child.get("link"))
        jtype = joint.get("type")
        if jtype not in JOINT_TYPES:
            raise URDFError(source, f"joint {jname!r} has unknown type {jtype!r}")
    roots = links - children
    if len(roots) != 1:
        raise URDFError(source, f"the links must form one tree; roots found: {sorted(roots)}")


def _check_inertial(link: ET.Element, source: str) -> None:
    """A link's ``<inertial>``: mass finite and >= 0 [kg], origin, inertia positive semi-definite."""
    inertial = link.find("inertial")
    if inertial is None:
        return
    where = f"link {link.get('name')!r}"
    mass = inertial.find("mass")
    try:
        m = float(mass.get("value")) if mass is not None else 0.0
    except (TypeError, ValueError):
        raise URDFError(source, f"{where} has a non-numeric mass") from None
    if not np.isfinite(m) or m < 0:
        raise URDFError(source, f"{where} has mass {m}; a mass must be finite and >= 0")
    _check_origin(inertial, where, source)
    inertia = inertial.find("inertia")
    if inertia is not None:
        ixx, ixy, ixz, iyy, iyz, izz = (
            _number(inertia, a, where, source, "0") for a in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        )
        eig = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
        if eig[0] < -1e-9 * max(1.0, abs(eig[-1])):
            raise URDFError(
                source, f"{where} has an inertia with eigenvalue {eig[0]:.3g}; it must be positive semi-definite"
            )


def _check_joint_values(joint: ET.Element, source: str) -> None:
    """A joint's origin, a nonzero axis (moving joints) and finite limits."""
    where = f"joint {joint.get('name')!r}"
    _check_origin(joint, where, source)
    axis = joint.find("axis")
    if axis is not None and joint.get("type") != "fixed":
        xyz = _numbers(axis, "xyz", 3, f"{where} <axis>", source)
        if np.linalg.norm(xyz) < 1e-9:
            raise URDFError(source, f"{where} has axis {xyz.tolist()}; an axis must be a nonzero vector")
    limit = joint.find("limit")
    if limit is not None:
        for attr in ("lower", "upper", "effort", "velocity"):
            if limit.get(attr) is not None:
                _number(limit, attr, f"{where} <limit>", source)


def _number(elem, attr, where, source, default=None) -> float:
    """A finite number from attribute ``attr`` of ``elem`` (``default`` when absent)."""
    text = elem.get(attr, default)
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise URDFError(source, f"{where} has {attr}={text!r}; expected a finite number") from None
    if not np.isfinite(value):
        raise URDFError(source, f"{where} has {attr}={text!r}; expected a finite number")
    return value


def _numbers(elem, attr, size, where, source) -> np.ndarray:
    """``size`` finite numbers from a space-separated attribute (absent: zeros)."""
    text = elem.get(attr)
    if text is None:
        return np.zeros(size)
    try:
        values = np.array([float(t) for t in text.split()])
    except ValueError:
        values = np.array([np.nan])
    if values.shape != (size,) or not np.all(np.isfinite(values)):
        raise URDFError(source, f"{where} has {attr}={text!r}; expected {size} finite numbers")
    return values


def _check_origin(elem, where, source) -> None:
    origin = elem.find("origin")
    if origin is not None:
        for attr in ("xyz", "rpy"):
            _numbers(origin, attr, 3, f"{where} <origin>", source)


def _check_unique(root, tag, source) -> None:
    seen: set[str] = set()
    for elem in root.findall(tag):
        name = elem.get("name")
        if name is None:
            raise URDFError(source, f"a <{tag}> has no name")
        if name in seen:
            raise URDFError(source, f"two <{tag}> elements are named {name!r}; names must be unique")
        seen.add(name)
