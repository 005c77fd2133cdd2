"""The units of a joint, by its type, written down once: every output that labels a joint's effort or position
(the results file's ``units`` attributes, hence the export headers and the xarray attrs; the report's axes;
``gfo check feasibility --find torque``) asks here.

A revolute or continuous joint's effort is a torque [N m] and its position an angle [rad]; a prismatic
joint's effort is a force [N] and its position a length [m]. A joint of unknown type (a results file
written before the types were stored, a stand-in builder) is taken as revolute.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

#: the 1-dof joint types gfocli supports (URDF names)
JOINT_TYPES = ("revolute", "continuous", "prismatic")

#: the type assumed where none is known
DEFAULT_JOINT_TYPE = "revolute"


def effort_unit(joint_type: str | None) -> str:
    """The unit of a joint's effort (torque limit, torque, residual): ``N`` for a prismatic joint, else ``N m``."""
    return "N" if joint_type == "prismatic" else "N m"


def position_unit(joint_type: str | None) -> str:
    """The unit of a joint's position: ``m`` for a prismatic joint, else ``rad``."""
    return "m" if joint_type == "prismatic" else "rad"


def joint_types_or_default(types: Sequence[str] | None, count: int) -> tuple[str, ...]:
    """``types`` as a tuple, or :data:`DEFAULT_JOINT_TYPE` ``count`` times when unknown (None or the wrong length)."""
    if types is None or len(types) != count:
        return (DEFAULT_JOINT_TYPE,) * count
    return tuple(str(t) for t in types)


def checked_joint_types(types: Sequence[str] | None, count: int, what: str) -> tuple[str, ...] | None:
    """Joint types as given (None stays None), checked: ``count`` of :data:`JOINT_TYPES` (ValueError)."""
    if types is None:
        return None
    out = tuple(str(t) for t in types)
    if len(out) != count or any(t not in JOINT_TYPES for t in out):
        raise ValueError(f"{what}: expected {count} of {', '.join(JOINT_TYPES)}, got {out!r}")
    return out


def unit_label(units: Iterable[str], default: str = "N m") -> str:
    """One label for a quantity over several entries: their unit when they share one, else the distinct
    units sorted and joined (``N, N m``, as a contact wrench's); ``default`` when there are none."""
    distinct = sorted(set(units))
    return ", ".join(distinct) if distinct else default


__all__ = [
    "DEFAULT_JOINT_TYPE", "JOINT_TYPES", "checked_joint_types", "effort_unit", "joint_types_or_default",
    "position_unit", "unit_label",
]
