"""The one error tree of gfocli.

Every error a user can cause is a :class:`GfoError`; the CLI catches it once per command, prints one line
and exits with code 2. An infeasible time step is *not* an error: it is a result with a status.
"""

from __future__ import annotations


class GfoError(Exception):
    """Base of every gfocli error."""


class ProblemError(GfoError):
    """A grasp problem has inconsistent data (shapes, non-positive friction, lower limit above upper...)."""


class ScenarioError(GfoError):
    """A scenario file is invalid.

    Args:
        file: path of the file at fault.
        key: key path inside the file, dotted (``contacts[2].mu``), or ``""``.
        message: what is wrong and what is expected.
        line: 1-based line in the file where YAML gives one.
    """

    def __init__(self, file: str, key: str, message: str, line: int | None = None):
        self.file = str(file)
        self.key = key
        self.message = message
        self.line = line
        where = self.file
        if line is not None:
            where += f":{line}"
        if key:
            where += f": {key}"
        super().__init__(f"{where}: {message}")


class RobotModelError(GfoError):
    """A robot model could not be loaded or does not have what the scenario names."""


class ResultsFileError(GfoError):
    """A results file is missing, unreadable or not a gfocli results file."""


class SolverError(GfoError):
    """A solver was asked for something it cannot do (unknown method, bad settings)."""
