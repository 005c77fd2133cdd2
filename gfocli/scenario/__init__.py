"""YAML scenarios, validated into frozen dataclasses (format: docs/scenario.md), laid out as the load pipeline:

- :mod:`.yamltree`: the file parsed once into a line-aware tree; the cursor the validators walk it with;
- :mod:`.overrides`: ``--set KEY=VALUE`` overrides applied to the tree (and the effective scenario text);
- :mod:`.validate`: the tree -> the validated blocks, whose dataclasses are in :mod:`.spec`;
- :mod:`.scenario`: :class:`Scenario` and the pipeline itself (:meth:`Scenario.load`).

Every user error is a :class:`~gfocli.exceptions.ScenarioError` with the file, the key path
(``contacts[2].mu``) and the YAML line. :attr:`Scenario.locations` keeps the line of every key path so
that later stages (the problem builder) can point at the YAML too (:meth:`Scenario.error`).
"""

from __future__ import annotations

from .overrides import (
    RULE_MAPPINGS,
    Override,
    apply,
    effective_text,
    format_value,
    parse_key,
    parse_override,
    parse_value,
)
from .scenario import Scenario, load_scenario
from .spec import (
    DEFAULT_HAND,
    ContactSpec,
    JointLimitRule,
    NormalSpec,
    ObjectShape,
    ObjectSpec,
    PoseSpec,
    RobotSpec,
    TorqueLimitSpec,
    TrajectorySpec,
    WrenchSpec,
)

__all__ = [
    "DEFAULT_HAND", "RULE_MAPPINGS", "ContactSpec", "JointLimitRule", "NormalSpec", "ObjectShape", "ObjectSpec",
    "Override", "PoseSpec", "RobotSpec", "Scenario", "TorqueLimitSpec", "TrajectorySpec", "WrenchSpec", "apply",
    "effective_text", "format_value", "load_scenario", "parse_key", "parse_override", "parse_value",
]
