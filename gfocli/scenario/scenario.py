"""The validated scenario and its one load pipeline.

    text --yamltree.parse--> line-aware tree --overrides.apply--> tree --validate--> Scenario

The file is parsed once. Without ``--set`` overrides the tree is validated as it is and every key keeps its
own line. With them, they change a plain copy of the tree (:mod:`gfocli.scenario.overrides`), which is
validated with the lines of the file's key paths: the line of a key in the file, or of its nearest parent
there when an override created it; an error names the override that set the key. The scenario's ``text``
is then the effective scenario (:func:`~gfocli.scenario.overrides.effective_text`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..exceptions import ScenarioError
from ..model.problem import Weights
from ..solvers.settings import SolverSettings
from . import validate
from .overrides import Override, apply_all, blame, effective_text, parse_override
from .spec import ContactSpec, ObjectSpec, RobotSpec, TorqueLimitSpec, TrajectorySpec, WrenchSpec
from .yamltree import Cursor, key_lines, nearest_line, parse, plain


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Args:
        name: short name; description: free text.
        path: the scenario file; text: its full YAML text (stored in results files).
        robot, object, contacts, torque_limits, wrench, trajectory: the validated blocks.
        hand_joints: regexes of the torque-limited joints, or per hand ``{hand: regexes}`` (hands not
            listed keep the default), or None (per hand, the joints the contacts' frames depend on).
        dt: resampling step [s] or None (the trajectory's own times); steps: cap on the step count.
        solver: solver settings; weights: cost weights.
        contact_tolerance: a contact further than this off the object's surface, or deeper inside it, warns
            [m] (where the object has a shape).
        locations: 1-based YAML line of each key path.
    """

    name: str
    path: Path
    text: str
    robot: RobotSpec
    object: ObjectSpec
    contacts: tuple[ContactSpec, ...]
    trajectory: TrajectorySpec
    torque_limits: TorqueLimitSpec = field(default_factory=TorqueLimitSpec)
    wrench: WrenchSpec = field(default_factory=WrenchSpec)
    hand_joints: tuple[str, ...] | Mapping[str, tuple[str, ...]] | None = None
    dt: float | None = None
    steps: int | None = None
    solver: SolverSettings = field(default_factory=SolverSettings)
    weights: Weights = field(default_factory=Weights)
    description: str = ""
    #: a contact further than this off the object's surface (or inside it) warns [m] (``contact/gap``)
    contact_tolerance: float = validate.CONTACT_TOLERANCE
    locations: Mapping[str, int] = field(default_factory=dict, repr=False)

    def line(self, key: str) -> int | None:
        """YAML line of a key path, or of its nearest recorded parent."""
        return nearest_line(self.locations, key)

    @property
    def hands(self) -> tuple[str, ...]:
        """The hands, in order of first appearance among the contacts (c = [c_1; ...; c_M])."""
        return tuple(dict.fromkeys(c.hand for c in self.contacts))

    def error(self, key: str, message: str) -> ScenarioError:
        """A ScenarioError at a key path of this scenario (for later stages: builder, robot)."""
        return ScenarioError(str(self.path), key, message, self.line(key))

    @classmethod
    def load(cls, path: str | Path, overrides: Sequence[Any] = ()) -> Scenario:
        """Read and validate a scenario file, with ``--set`` overrides (:mod:`gfocli.scenario.overrides`)."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as err:
            raise ScenarioError(str(p), "", f"cannot read the scenario: {err.strerror or err}") from err
        except UnicodeDecodeError as err:
            raise ScenarioError(
                str(p), "", f"not a scenario: not UTF-8 text (byte {err.start}), a binary file"
            ) from None
        return cls.from_text(text, p, overrides)

    @classmethod
    def from_text(cls, text: str, path: str | Path = "<scenario>", overrides: Sequence[Any] = ()) -> Scenario:
        """Validate YAML text; relative paths resolve against ``path``'s folder. ``overrides``
        (``KEY=VALUE`` strings or :class:`~gfocli.scenario.overrides.Override`) change the tree before
        validation."""
        p = Path(path)
        ovs = [parse_override(o) if isinstance(o, str) else o for o in overrides]
        try:
            return _load(text, p, ovs)
        except RecursionError:
            raise ScenarioError(str(p), "", "the YAML is nested too deeply") from None


def load_scenario(path: str | Path, overrides: Sequence[Any] = ()) -> Scenario:
    """Read and validate a scenario file (:meth:`Scenario.load`)."""
    return Scenario.load(path, overrides)


def _load(text: str, path: Path, overrides: Sequence[Override]) -> Scenario:
    """Parse once, apply the overrides to the tree, validate it (see the module docstring)."""
    file = str(path)
    tree = parse(text, file)
    if not overrides or not isinstance(tree, dict):
        return _validated(tree, path, text)
    file_lines = key_lines(tree)
    tree = plain(tree)  # overrides change a copy without aliases: a YAML alias is not changed with its anchor
    set_by = apply_all(tree, overrides, file, file_lines)
    try:
        return _validated(tree, path, effective_text(path, tree, overrides), file_lines)
    except ScenarioError as err:
        raise blame(err, file, set_by) from None


def _validated(tree: Any, path: Path, text: str, file_lines: Mapping[str, int] | None = None) -> Scenario:
    """The Scenario of a tree; ``file_lines``: the file's line of each key path when overrides changed it
    (the root then has no line)."""
    locations: dict[str, int] = {}
    root = Cursor(str(path), "", tree, 1 if file_lines is None else None, locations, file_lines)
    base = path.parent if path.parent != Path("") else Path(".")
    fields = validate.scenario_fields(root, base)
    return Scenario(path=path, text=text, locations=locations, **fields)


__all__ = ["Scenario", "load_scenario"]
