"""The layout of a results file, written down once: dataset names, their types, dimensions, units and
descriptions, the coordinates of the dimensions, the root attributes and the layout's version.

The writer (:mod:`gfocli.results.writer`) creates what this module describes; the reader's checks
(:mod:`gfocli.results.validate`) compare a file with :data:`DATASETS`. ``docs/results.md`` is the same
contract in prose.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.contacts import ContactSet
from ..units import effort_unit, joint_types_or_default, position_unit

#: the version of the layout this gfocli writes (root attribute ``layout_version``): raised when a change
#: would make a reader of the previous version misread the file. 2: every dataset chunked with HDF5's
#: Fletcher-32 checksum, names as fixed-length UTF-8 strings (1: variable-length, no checksums); the hands'
#: wrenches and load shares, the torque-margin share (was ``load_sharing``), the friction reserve, the
#: binding sets of infeasible steps
LAYOUT_VERSION = 2

#: the oldest layout this gfocli reads (no release wrote layout 1: its files are run again)
OLDEST_LAYOUT = 2

#: How each part of a file is protected against corruption (``docs/results.md``, "Checksums"):
#:
#: - every dataset, per-step or static, coordinates included, is chunked with HDF5's Fletcher-32 filter
#:   (after deflate where compressed): a changed byte in its stored data is a read error of that dataset,
#:   which the reader reports naming it, never a value. The per-step datasets' deflated chunks carry the
#:   checksum the writer's deflate thread appends (:func:`gfocli.results.chunks.fletcher32`); the others
#:   get it from HDF5's filter pipeline;
#: - names (contact, joint, hand names and the coordinates' labels) are fixed-length strings, so that
#:   their bytes are in the checksummed chunks (variable-length strings keep theirs in the global heap,
#:   which HDF5 does not checksum);
#: - the object headers, B-trees and chunk indexes of the 1.10+ file format (``libver="latest"``), where
#:   the attributes live, carry HDF5's own metadata checksums (a mismatch: an HDF5 error at open or read);
#: - HDF5's global heap, which HDF5 does not checksum, holds the text of the string attributes
#:   (``scenario_yaml``, ``units``...) and the dimension scales' references: the root and every dataset
#:   carry ``gfocli_digest``, the CRC-32 of their text attributes and dimension names
#:   (:func:`gfocli.results.validate.seal`, checked at open);
#: - what no checksum covers is checked by value (:mod:`gfocli.results.validate`): the type, shape and
#:   dimension sizes of every dataset of :data:`DATASETS` and of the coordinates, the counts
#:   ``steps_done`` / ``steps_total`` and ``layout_version``, the status codes, the attributes' types.

#: the hands' names (M,), in the column order of the ``hand/`` datasets
HAND_DATASET = "hand/name"

#: root attributes every results file has
ROOT_ATTRIBUTES = (
    "gfocli_version", "layout_version", "scenario_yaml", "created_utc", "solver", "steps_total", "steps_done",
    "complete",
)

#: root attributes of the run's time split [s] and real-time factor [-], written when the run ends (NaN in a
#: file whose writer was killed, or written by :class:`~gfocli.results.writer.ResultsWriter` without
#: :meth:`~gfocli.results.writer.ResultsWriter.record_timing`)
TIMING_ATTRIBUTES = (
    "time_wall", "time_startup", "time_build", "time_solve", "time_write", "time_other", "trajectory_time",
    "real_time_factor",
)

#: datasets with one row per time step that every results file has
STEP_DATASETS = (
    "time",
    "contact/wrench",
    "joint/tau_lower",
    "joint/tau_upper",
    "joint/torque",
    "joint/residual",
    "problem/active",
    "solver/status",
    "solver/objective",
    "solver/iterations",
    "solver/iterations_initial",
    "solver/solve_time",
    "solver/kkt_residual",
    "solver/active_constraints",
    "solver/lambda_min",
    "hand/torque_margin_share",
    "hand/wrench",
    "hand/load_share",
    "contact/binding",
    "joint/binding",
)

#: per-step datasets written only with ``store_problem=True``: enough to re-solve any step
PROBLEM_DATASETS = ("problem/grasp_matrix", "problem/jacobian", "problem/tau_external", "problem/wrench")

#: per-step world geometry (robot, contacts, object; drawn by ``gfo view``), written with the problem data
#: when the writer is given the robot's joints
GEOMETRY_DATASETS = (
    "robot/q", "contact/position_world", "contact/frame_world", "contact/force_world", "object/position",
    "object/rotation",
)

#: per-step contact geometry against the object's shape (:mod:`gfocli.analysis.contact_gap`), written
#: together where the scenario's object has a ``shape``
GAP_DATASETS = ("contact/gap", "contact/normal_angle")

#: static datasets (no time axis) every results file has
STATIC_DATASETS = (
    "contact/name", "contact/hand", "contact/model", "contact/mu", "contact/mu_t", "contact/friction_reserve",
    "joint/name", "joint/hand", HAND_DATASET,
)

REQUIRED_DATASETS = STATIC_DATASETS + STEP_DATASETS

#: the root attribute that says what a file holds (:data:`CONTENTS`); a file without it holds forces
CONTENTS_ATTRIBUTE = "contents"

#: what a results file can hold: ``forces``, a run's (``gfo run``: the forces, torques and solver data of
#: every step, :data:`REQUIRED_DATASETS`), or ``margins``, a margins file (``gfo check feasibility -o``:
#: every step's exact margins, :data:`MARGIN_DATASETS`, with no forces: :data:`MARGINS_FILE_DATASETS`)
CONTENTS = ("forces", "margins")


@dataclass(frozen=True)
class Dataset:
    """What a dataset of the layout holds: its kind (``s`` strings, ``f`` numbers, ``i`` integers, ``b``
    booleans) and the names of its dimensions (``time`` first for a per-step dataset)."""

    kind: str
    dims: tuple[str, ...]

    @property
    def per_step(self) -> bool:
        return bool(self.dims) and self.dims[0] == "time"


def _step(kind: str, *dims: str) -> Dataset:
    return Dataset(kind, ("time", *dims))


#: every dataset of the layout (coordinates aside), by path. A per-step dataset missing here (one that a
#: writer spec adds) gets the dimensions of its spec's ``dims``, else generic ones ``<name>_1``, ``<name>_2``...
DATASETS: dict[str, Dataset] = {
    "contact/name": Dataset("s", ("contact",)),
    "contact/hand": Dataset("s", ("contact",)),
    "contact/model": Dataset("s", ("contact",)),
    "contact/mu": Dataset("f", ("contact",)),
    "contact/mu_t": Dataset("f", ("contact",)),
    "contact/friction_reserve": Dataset("f", ("contact",)),
    "joint/name": Dataset("s", ("joint",)),
    "joint/hand": Dataset("s", ("joint",)),
    "joint/type": Dataset("s", ("joint",)),
    HAND_DATASET: Dataset("s", ("hands",)),
    "robot/joint_name": Dataset("s", ("configuration",)),
    "robot/joint_type": Dataset("s", ("configuration",)),
    "time": _step("f"),
    "contact/wrench": _step("f", "contact", "component"),
    "contact/drift": _step("f", "contact", "drift"),
    "contact/gap": _step("f", "contact"),
    "contact/normal_angle": _step("f", "contact"),
    "joint/tau_lower": _step("f", "joint"),
    "joint/tau_upper": _step("f", "joint"),
    "joint/torque": _step("f", "joint"),
    "joint/residual": _step("f", "constraint"),
    "problem/grasp_matrix": _step("f", "wrench_axis", "wrench_entry"),
    "problem/jacobian": _step("f", "wrench_entry", "joint"),
    "problem/tau_external": _step("f", "joint"),
    "problem/wrench": _step("f", "wrench_axis"),
    "problem/active": _step("b", "constraint"),
    "solver/status": _step("i"),
    "solver/objective": _step("f"),
    "solver/iterations": _step("i"),
    "solver/iterations_initial": _step("i"),
    "solver/solve_time": _step("f"),
    "solver/kkt_residual": _step("f"),
    "solver/active_constraints": _step("i"),
    "solver/lambda_min": _step("f"),
    "hand/torque_margin_share": _step("f", "hands"),
    "hand/wrench": _step("f", "hands", "wrench_axis"),
    "contact/binding": _step("b", "contact"),
    "margin/force": _step("f"),
    "margin/force_status": _step("i"),
    "margin/force_binding_contact": _step("b", "contact"),
    "margin/force_binding_joint": _step("b", "constraint"),
    "margin/torque": _step("f"),
    "margin/torque_status": _step("i"),
    "margin/torque_binding_contact": _step("b", "contact"),
    "margin/torque_binding_joint": _step("b", "constraint"),
    "joint/binding": _step("b", "constraint"),
    "hand/load_share": _step("f", "hands"),
    # world-frame data of the 3D view (when the writer stores them)
    "robot/q": _step("f", "configuration"),
    "contact/position_world": _step("f", "contact", "xyz"),
    "contact/force_world": _step("f", "contact", "xyz"),
    "contact/frame_world": _step("f", "contact", "xyz", "frame_axis"),
    "object/position": _step("f", "xyz"),
    "object/rotation": _step("f", "xyz", "frame_axis"),
}

#: named dimensions of the per-step datasets after their first axis, ``time`` (HDF5 dimension scales, so that
#: netCDF readers such as ``xr.open_dataset(file, group="joint")`` get named dims and coordinates). A per-step
#: dataset missing here gets generic dimensions ``<name>_1``, ``<name>_2``... indexed 0, 1, ...
DIMENSIONS: dict[str, tuple[str, ...]] = {name: d.dims[1:] for name, d in DATASETS.items() if d.per_step}

#: how the reader's messages write the size of each dimension (``n`` contacts, ``N`` joints, ``m`` = 3 or 4,
#: ``*`` any size); a dimension missing here is written by its name
SIZE_SYMBOLS = {
    "contact": "n", "component": "m", "joint": "N", "constraint": "2N", "hands": "*", "wrench_entry": "nm",
    "wrench_axis": "6", "xyz": "3", "frame_axis": "3", "drift": "2", "configuration": "nq",
}

#: dimensions whose coordinate is in the root group, for every group (``/hand`` is the group of the hands'
#: names, so the hands' dimension is ``hands``)
ROOT_DIMENSIONS = ("hands",)

#: names of the components of a contact wrench c_i = [c_x, c_y, c_z(, c_t)] and of an object wrench
COMPONENTS = ("x", "y", "z", "t")
WRENCH_AXES = ("force_x", "force_y", "force_z", "moment_x", "moment_y", "moment_z")

#: the weights stored as attributes of the ``problem`` group
WEIGHT_NAMES = ("w_pf", "w_pt", "w_bF", "w_bT")

#: units and description of each static dataset
STATIC_UNITS: dict[str, tuple[str, str]] = {
    "contact/name": ("-", "contact names"),
    "contact/hand": ("-", "hand of each contact"),
    "contact/model": ("-", "contact model (pcwf, sfc)"),
    "contact/mu": ("-", "friction coefficient (the true one; friction use is reported against it)"),
    "contact/mu_t": ("m", "torsional friction coefficient (1 for pcwf contacts, unused)"),
    "contact/friction_reserve": ("-", "friction reserve s: the forces were optimised with mu / s and mu_t / s"),
    "joint/name": ("-", "actuated joint names"),
    "robot/joint_name": ("-", "independent joints of robot/q"),
    "joint/type": ("-", "type of each actuated joint (revolute, continuous, prismatic): N m and rad, or N and m"),
    "robot/joint_type": ("-", "type of each joint of robot/q (revolute, continuous, prismatic)"),
    HAND_DATASET: ("-", "the hands, in the column order of the hand/ datasets"),
    "joint/hand": ("-", "hand of each joint: a hand name, hands joined by '+' (a joint of several hands) or ''"),
}


@dataclass(frozen=True)
class Spec:
    """One per-step dataset: row shape, dtype, units, whether it is gzip-compressed."""

    row: tuple[int, ...]
    dtype: type
    units: str
    compress: bool = False
    description: str = ""
    #: with HDF5's shuffle filter before deflate (only when ``compress``): better for smooth values; worse
    #: and slower for mostly-zero or matrix-valued rows (J deflates 11x unshuffled, 8.6x shuffled)
    shuffle: bool = True
    #: names of the axes after time (default: :data:`DIMENSIONS`, else generic names)
    dims: tuple[str, ...] = ()
    #: for a dataset that mixes units along one axis: (that axis's dimension, the unit of each entry);
    #: ``units`` is then the unit of the first entry
    units_by: tuple[str, tuple[str, ...]] | None = None

    @property
    def fill(self) -> Any:
        if self.dtype is np.float64:
            return np.nan
        if self.dtype is np.bool_:
            return False
        return -1


def _per_entry(dim: str, units: Sequence[str], default: str) -> dict[str, Any]:
    """``units`` and ``units_by`` of a :class:`Spec` whose entries along ``dim`` have the given units: one
    unit when they share it (``units_by`` only for a mixed axis, so a file of revolute joints is as before)."""
    if not units:
        return {"units": default}
    if len(set(units)) == 1:
        return {"units": units[0]}
    return {"units": units[0], "units_by": (dim, tuple(units))}


#: per-step datasets of the exact feasibility margins (``gfo run --margins``, ``gfo check feasibility -o``):
#: the numbers ``gfo check feasibility`` prints (:func:`gfocli.analysis.feasibility.load_margins`)
MARGIN_DATASETS = (
    "margin/force", "margin/force_status", "margin/force_binding_contact", "margin/force_binding_joint",
    "margin/torque", "margin/torque_status", "margin/torque_binding_contact", "margin/torque_binding_joint",
)

#: what a margins file (``contents = "margins"``) must have: the static datasets, ``time`` and the margins
MARGINS_FILE_DATASETS = (*STATIC_DATASETS, "time", *MARGIN_DATASETS)

#: the per-step datasets a margins file stores with the problem data (``store_problem``): enough to rebuild
#: and re-solve any step, as in a run's file
MARGINS_FILE_PROBLEM = (*PROBLEM_DATASETS, "joint/tau_lower", "joint/tau_upper", "problem/active")


def required_datasets(contents: str) -> tuple[str, ...]:
    """The datasets a file of ``contents`` (:data:`CONTENTS`) must have."""
    return MARGINS_FILE_DATASETS if contents == "margins" else REQUIRED_DATASETS


#: the status codes of ``margin/force_status`` and ``margin/torque_status`` (their ``names``/``codes``
#: attributes): :data:`gfocli.analysis.margins.MARGIN_STATUS`


def margin_specs(n: int, N: int) -> dict[str, Spec]:
    """The per-step datasets of the margins (:data:`MARGIN_DATASETS`) for n contacts and N joints."""
    f8, i4, b = np.float64, np.int32, np.bool_
    out: dict[str, Spec] = {}
    for which, unit, what in (("force", "N", "force margin: how far inside its friction cone the closest contact "
                               "can be kept, every torque limit held (inf: unbounded, NaN: none)"),
                              ("torque", "-", "torque margin: the fraction of each torque limit that can be kept "
                               "in reserve, inside the friction cones (inf: unbounded or no limits, NaN: none)")):
        out[f"margin/{which}"] = Spec((), f8, unit, description=what)
        out[f"margin/{which}_status"] = Spec((), i4, "-", description=f"how the {which} margin ended, see the "
                                             "attributes names/codes")
        out[f"margin/{which}_binding_contact"] = Spec((n,), b, "-", description=f"contacts binding the {which} "
                                                      "margin", dims=("contact",))
        out[f"margin/{which}_binding_joint"] = Spec((2 * N,), b, "-", description=f"torque constraints [lower; "
                                                    f"upper] binding the {which} margin", dims=("constraint",))
    return out


def gap_specs(n: int) -> dict[str, Spec]:
    """The per-step datasets of the contacts' geometry against the object's shape (:data:`GAP_DATASETS`)."""
    return {
        "contact/gap": Spec((n,), np.float64, "m", description="signed distance of each contact point to the "
                            "object's surface (< 0: inside)"),
        "contact/normal_angle": Spec((n,), np.float64, "rad", description="angle between each contact's normal "
                                     "and the surface's inward normal at the nearest surface point"),
    }


def step_specs(
    contacts: ContactSet, m: int, N: int, M: int, *, store_problem: bool, nq: int | None,
    joint_types: Sequence[str] | None = None, robot_joint_types: Sequence[str] | None = None,
) -> dict[str, Spec]:
    """The per-step datasets of a run, in the order they are created: ``m`` the largest contact-wrench size,
    ``N`` joints, ``M`` hands; the problem data with ``store_problem``, the world geometry when ``nq`` (the
    robot's independent joints) is given. ``joint_types`` (N) and ``robot_joint_types`` (nq) give the
    units of each joint's effort and position (:mod:`gfocli.units`; revolute where not given)."""
    n, nm = contacts.n, contacts.nm
    f8, i4, i8, b = np.float64, np.int32, np.int64, np.bool_
    effort = [effort_unit(t) for t in joint_types_or_default(joint_types, N)]
    by_joint = _per_entry("joint", effort, "N m")
    by_constraint = _per_entry("constraint", effort + effort, "N m")
    specs = {
        "time": Spec((), f8, "s", description="time of the step"),
        "contact/wrench": Spec(
            (n, m), f8, "N",
            description="contact-frame wrench c_i = [c_x, c_y, c_z(, c_t)]; pcwf contacts padded with 0",
            units_by=("component", ("N", "N", "N", "N m")) if m == 4 else None,
        ),
        "contact/drift": Spec(
            (n, 2), f8, "m",
            description="drift of each contact on the object since step 0: position [m], normal [rad]",
            units_by=("drift", ("m", "rad")),
        ),
        "joint/tau_lower": Spec((N,), f8, **by_joint, description="lower torque limit tau_L (-inf: none)"),
        "joint/tau_upper": Spec((N,), f8, **by_joint, description="upper torque limit tau_H (inf: none)"),
        "joint/torque": Spec((N,), f8, **by_joint, description="tau = J^T c + tau_e, eq. (4)"),
        "joint/residual": Spec((2 * N,), f8, **by_constraint, description="[tau - tau_L, tau_H - tau], eq. (10)"),
    }
    if store_problem:
        specs |= {
            "problem/grasp_matrix": Spec(
                (6, nm), f8, "-", True, "grasp map G, eq. (1)", shuffle=False,
                units_by=("wrench_axis", ("-", "-", "-", "m", "m", "m")),
            ),
            "problem/jacobian": Spec(
                (nm, N), f8, "m", True, "hand Jacobian J, eq. (4) (per rad)", shuffle=False,
                units_by=("wrench_entry", tuple(
                    "m" if j < 3 else "-" for mi in contacts.m for j in range(int(mi))
                )),
            ),
            "problem/tau_external": Spec(
                (N,), f8, **by_joint, compress=False, description="tau_e = M qdd + C qd + g, eq. (4)"
            ),
            "problem/wrench": Spec(
                (6,), f8, "N", True, "h_e, the wrench G c must equal, eq. (1)",
                units_by=("wrench_axis", ("N", "N", "N", "N m", "N m", "N m")),
            ),
        }
    if nq is not None:
        position = [position_unit(t) for t in joint_types_or_default(robot_joint_types, nq)]
        specs |= {
            "robot/q": Spec(
                (nq,), f8, **_per_entry("configuration", position, "rad"), compress=False,
                description="independent joint positions (m for a prismatic joint)",
            ),
            "contact/position_world": Spec((n, 3), f8, "m", True, "contact points, world frame"),
            "contact/frame_world": Spec(
                (n, 3, 3), f8, "-", True, "contact frames [x y z] (z: inward normal), world frame",
                shuffle=False,
            ),
            "contact/force_world": Spec(
                (n, 3), f8, "N", False, "force part of the contact wrench, world frame (NaN: infeasible)"
            ),
            "object/position": Spec((3,), f8, "m", True, "object frame origin, world frame"),
            "object/rotation": Spec((3, 3), f8, "-", True, "object frame orientation, world frame", shuffle=False),
        }
    specs |= {
        "problem/active": Spec(
            (2 * N,), b, "-", description="active torque constraints [lower; upper]"
        ),
        "solver/status": Spec((), i4, "-", description="status code, see the attributes names/codes"),
        "solver/objective": Spec((), f8, "-", description="Phi, eq. (18)"),
        "solver/iterations": Spec((), i8, "-", description="optimisation iterations"),
        "solver/iterations_initial": Spec((), i8, "-", description="initial-point iterations"),
        "solver/solve_time": Spec((), f8, "s", description="wall time of the step's solve (a step of a compiled "
                                                       "block: its share of the block's, by its cycles)"),
        "solver/kkt_residual": Spec((), f8, "-", description="stopping measure of the solver"),
        "solver/active_constraints": Spec(
            (), i8, "-", description="number of active torque constraints"
        ),
        "solver/lambda_min": Spec(
            (), f8, "N", description="smallest eigenvalue of P (its cone blocks in N, its torque blocks in N m)"
        ),
        "hand/torque_margin_share": Spec(
            (M,), f8, "-", description="the paper's load-sharing coefficient (35): each hand's share of the "
            "torque margin, delta_h / (delta_1 + ... + delta_M), columns as hand/name"
        ),
        "hand/wrench": Spec(
            (M, 6), f8, "N", description="the wrench each hand applies to the object, G_h c_h (world frame, "
            "about the object reference point); the hands' wrenches sum to h_e",
            units_by=("wrench_axis", ("N", "N", "N", "N m", "N m", "N m")),
        ),
        "contact/binding": Spec(
            (n,), b, "-", description="contacts whose friction cone binds the step's feasibility margin "
            "(an infeasible step: phase I's verdict; false on a solved step)"
        ),
        "joint/binding": Spec(
            (2 * N,), b, "-", description="torque constraints [lower; upper] that bind the step's feasibility "
            "margin (an infeasible step: phase I's verdict; false on a solved step)"
        ),
        "hand/load_share": Spec(
            (M,), f8, "-", description="the share of the load each hand carries, f_h . f / |f|^2 with f the "
            "total force of the hands (sums to 1)"
        ),
    }
    return specs


def coordinates(
    contacts: ContactSet, joints: Sequence[str], hands: Sequence[str], m: int,
    robot_joints: Sequence[str] | None,
) -> dict[str, tuple[list[str], str, str]]:
    """Labels, units and description of each named dimension's coordinate (``m``: the largest
    contact-wrench size; ``robot_joints``: the robot's independent joints, when the geometry is stored)."""
    return {
        "contact": (list(contacts.names), "-", "contact names"),
        "component": (list(COMPONENTS[:m]), "-", "components of a contact wrench c_i"),
        "drift": (["position", "normal"], "-", "the two drifts of a contact on the object"),
        "joint": (list(joints), "-", "actuated joint names"),
        "constraint": (
            [f"{j}:lower" for j in joints] + [f"{j}:upper" for j in joints], "-",
            "torque constraints [lower; upper] of the joints, as in joint/residual and problem/active",
        ),
        "hands": (list(hands), "-", "the hands, in the column order of the hand/ datasets"),
        "wrench_axis": (list(WRENCH_AXES), "-", "components of the object wrench h_e"),
        "xyz": (["x", "y", "z"], "-", "world axes (rows of a rotation matrix)"),
        **({"configuration": (list(robot_joints), "-", "independent joints of robot/q")}
           if robot_joints is not None else {}),
        "frame_axis": (["x", "y", "z"], "-", "axes of a frame (columns of a rotation matrix)"),
        "wrench_entry": (
            [f"{name}:{COMPONENTS[j]}" for name, mi in zip(contacts.names, contacts.m, strict=True)
             for j in range(int(mi))],
            "-", "entries of the stacked contact wrench c (contact:component)",
        ),
    }


__all__ = [
    "COMPONENTS", "DATASETS", "DIMENSIONS", "GAP_DATASETS", "GEOMETRY_DATASETS", "HAND_DATASET", "LAYOUT_VERSION",
    "OLDEST_LAYOUT", "PROBLEM_DATASETS", "REQUIRED_DATASETS", "ROOT_ATTRIBUTES", "ROOT_DIMENSIONS", "SIZE_SYMBOLS",
    "STATIC_DATASETS", "STATIC_UNITS", "STEP_DATASETS", "TIMING_ATTRIBUTES", "WEIGHT_NAMES", "WRENCH_AXES",
    "CONTENTS", "CONTENTS_ATTRIBUTE", "MARGIN_DATASETS", "MARGINS_FILE_DATASETS", "MARGINS_FILE_PROBLEM",
    "Dataset", "Spec", "coordinates", "gap_specs", "margin_specs", "required_datasets",
    "step_specs",
]
