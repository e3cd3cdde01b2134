"""The elements and attributes URDF defines inside ``<link>`` and ``<joint>``.

A misspelt name there (``<orgin>`` in a joint, ``lowr=`` in a ``<limit>``) would
otherwise be skipped without a word and leave the kinematics wrong, so
:func:`unknown_markup` lists every name the URDF specification does not
define below those two elements. Top-level children of ``<robot>`` other than
``link`` and ``joint`` (``material``, ``transmission``, ``gazebo``,
``ros2_control``, ...) are extension points and are not checked; nor are
namespaced names (``xacro:...``), which belong to other vocabularies. A few
non-standard names that widely used robot files carry on purpose are accepted
too (:data:`EXTENSION_CHILDREN`, :data:`EXTENSION_ATTRIBUTES`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from lxml import etree

__all__ = [
    "ATTRIBUTES",
    "CHILDREN",
    "EXTENSION_ATTRIBUTES",
    "EXTENSION_CHILDREN",
    "unknown_markup",
]

_ORIGIN = frozenset({"xyz", "rpy"})

#: Element -> the child elements URDF defines for it (checked from <link> and <joint> down).
CHILDREN: Mapping[str, frozenset[str]] = {
    "link": frozenset({"inertial", "visual", "collision"}),
    "inertial": frozenset({"origin", "mass", "inertia"}),
    "visual": frozenset({"origin", "geometry", "material"}),
    "collision": frozenset({"origin", "geometry"}),
    "geometry": frozenset({"box", "cylinder", "sphere", "mesh", "capsule"}),
    "material": frozenset({"color", "texture"}),
    "joint": frozenset(
        {
            "origin", "parent", "child", "axis", "calibration", "dynamics", "limit",
            "mimic", "safety_controller",
        }
    ),
}

#: Element -> the attributes URDF defines for it.
ATTRIBUTES: Mapping[str, frozenset[str]] = {
    "link": frozenset({"name"}),
    "inertial": frozenset(),
    "origin": _ORIGIN,
    "mass": frozenset({"value"}),
    "inertia": frozenset({"ixx", "ixy", "ixz", "iyy", "iyz", "izz"}),
    "visual": frozenset({"name"}),
    "collision": frozenset({"name"}),
    "geometry": frozenset(),
    "box": frozenset({"size"}),
    "cylinder": frozenset({"radius", "length"}),
    "capsule": frozenset({"radius", "length"}),
    "sphere": frozenset({"radius"}),
    "mesh": frozenset({"filename", "scale"}),
    "material": frozenset({"name"}),
    "color": frozenset({"rgba"}),
    "texture": frozenset({"filename"}),
    "joint": frozenset({"name", "type"}),
    "parent": frozenset({"link"}),
    "child": frozenset({"link"}),
    "axis": frozenset({"xyz"}),
    "calibration": frozenset({"rising", "falling", "reference_position"}),
    "dynamics": frozenset({"damping", "friction"}),
    "limit": frozenset({"lower", "upper", "effort", "velocity"}),
    "mimic": frozenset({"joint", "multiplier", "offset"}),
    "safety_controller": frozenset(
        {"soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"}
    ),
}

#: Non-URDF child elements accepted without a warning, with the files that use them.
EXTENSION_CHILDREN: Mapping[str, frozenset[str]] = {
    "link": frozenset({"contact"}),  # pybullet contact parameters
    "collision": frozenset({"material", "verbose"}),  # exporters' colours; PR2
}

#: Non-URDF attributes accepted without a warning, with the files that use them.
EXTENSION_ATTRIBUTES: Mapping[str, frozenset[str]] = {
    "link": frozenset({"type"}),  # PR2
    "joint": frozenset({"dont_collapse"}),  # sdformat: keep a fixed joint's frame
    "dynamics": frozenset({"D", "K", "mu_coulomb", "mu_viscous"}),  # Franka
    "limit": frozenset({"command_effort", "current", "gear_velocity"}),  # ANYmal
}


def _plain(name: object) -> bool:
    """True for a name without a namespace (lxml writes namespaced ones as ``{uri}local``)."""
    return isinstance(name, str) and not name.startswith("{")


def _label(el: etree._Element) -> str:
    name = el.get("name")
    return f"<{el.tag} name={name!r}>" if name is not None else f"<{el.tag}>"


def unknown_markup(root: etree._Element, what: str = "URDF") -> Iterator[str]:
    """One message per element or attribute URDF does not define below a ``<link>``/``<joint>``.

    Messages come in document order; each names the unknown name, the element
    holding it, the owning link or joint, the line, and the valid names.
    """
    for top in root:
        if top.tag in ("link", "joint"):
            yield from _check(top, "", what)


def _check(el: etree._Element, owner: str, what: str) -> Iterator[str]:
    """Messages for ``el`` and its subtree; ``owner`` labels its link or joint ("" at the top)."""
    # Recursion depth is bounded: the parser refuses documents nested deeper than 256.
    held = f"{_label(el)} of {owner}" if owner else _label(el)
    valid_attrs = ATTRIBUTES.get(el.tag, frozenset())
    accepted = valid_attrs | EXTENSION_ATTRIBUTES.get(el.tag, frozenset())
    for attr in el.attrib:
        if _plain(attr) and attr not in accepted:
            yield (
                f"{what} line {el.sourceline}: unknown attribute {attr!r} in {held} "
                f"(valid: {sorted(valid_attrs)})"
            )
    valid_children = CHILDREN.get(el.tag, frozenset())
    extensions = EXTENSION_CHILDREN.get(el.tag, frozenset())
    for child in el:
        if not _plain(child.tag) or child.tag in extensions:
            continue
        if child.tag in valid_children:
            yield from _check(child, owner or held, what)
        else:
            yield (
                f"{what} line {child.sourceline}: unknown element <{child.tag}> in {held} "
                f"(valid: {sorted(valid_children)})"
            )
