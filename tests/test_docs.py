"""The docs agree with the files: a YAML example that names a shipped file is that file, every command of
``gfo`` is in docs/cli.md, every optional extra is in the README.

The convention for a documented copy of a shipped file: a fenced ``yaml`` block whose first line is the
comment ``# <path>`` (a path from the repository root), or whose preceding paragraph ends with the path in
backticks and a colon (``... `scenarios/sweeps/bottle-mu-limits.yaml`:``). Both are compared after parsing
(comments and layout may differ, the content may not)."""

from __future__ import annotations

import re
from pathlib import Path

import click
import pytest
import yaml

from gfocli.cli import cli

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]

_FENCE = re.compile(r"^```ya?ml\s*$")
_TITLE = re.compile(r"`([\w./-]+\.ya?ml)`:\s*$")
_FIRST = re.compile(r"^#\s*([\w./-]+\.ya?ml)\s*$")


def documented_files() -> list[tuple[str, int, str, str]]:
    """(doc, line, shipped path, block text) of every YAML block that names a shipped file."""
    found = []
    for md in DOCS:
        lines = md.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines):
            if not _FENCE.match(line):
                continue
            end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
            block = "\n".join(lines[i + 1 : end])
            before = next((lines[j] for j in range(i - 1, -1, -1) if lines[j].strip()), "")
            named = _FIRST.match(lines[i + 1]) or _TITLE.search(before)
            if named:
                found.append((md.relative_to(ROOT).as_posix(), i + 1, named.group(1), block))
    return found


def test_the_convention_finds_the_documented_sweep_file():
    assert "scenarios/sweeps/bottle-mu-limits.yaml" in {path for _, _, path, _ in documented_files()}


@pytest.mark.parametrize("doc, line, path, block", documented_files(), ids=lambda x: str(x)[:40])
def test_a_documented_file_is_the_shipped_file(doc, line, path, block):
    shipped = ROOT / path
    assert shipped.is_file(), f"{doc}:{line} names {path}, which is not a file of the repository"
    assert yaml.safe_load(block) == yaml.safe_load(shipped.read_text(encoding="utf-8")), (
        f"{doc}:{line}: the example differs from {path}"
    )


def commands(group: click.Group, prefix: str = "gfo") -> list[str]:
    out = []
    for name, cmd in group.commands.items():
        out.append(f"{prefix} {name}")
        if isinstance(cmd, click.Group):
            out += commands(cmd, f"{prefix} {name}")
    return out


def test_every_command_is_in_cli_md():
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    every = commands(cli)
    assert {"gfo view", "gfo sweep", "gfo bench solvers", "gfo check feasibility"} <= set(every)
    missing = [c for c in every if f"`{c}`" not in text and f"`{c} " not in text]
    assert not missing, f"docs/cli.md does not name {missing}"


def test_every_optional_extra_is_in_the_readme():
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    missing = [e for e in extras if f"'.[{e}]'" not in readme]
    assert not missing, f"the README's extras omit {missing}"


def _section_blocks(doc: Path, heading: str) -> list[str]:
    """The python blocks of the section of ``doc`` under ``## heading`` (to the next ``## ``)."""
    text = doc.read_text(encoding="utf-8")
    start = text.index(f"\n## {heading}\n")
    end = text.find("\n## ", start + 1)
    return re.findall(r"```python\n(.*?)```", text[start : end if end > 0 else None], flags=re.S)


def test_the_control_loop_examples_run_as_written(tmp_path):
    """docs/python-api.md, "Use the optimiser in a control loop": each python block, run from the
    repository's root in a fresh interpreter (as a user would paste it)."""
    import subprocess
    import sys

    blocks = _section_blocks(ROOT / "docs" / "python-api.md", "Use the optimiser in a control loop")
    assert len(blocks) == 2, "the section has a scenario example and an arrays example"
    outputs = []
    for i, block in enumerate(blocks):
        script = tmp_path / f"example{i}.py"
        script.write_text(block, encoding="utf-8")
        out = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
        outputs.append(out.stdout)
    assert "500 torque commands; last: Solution(optimal" in outputs[0] and "holding" not in outputs[0]
    assert "30 torque-limited hand joints" in outputs[0]
    assert outputs[1].startswith("optimal ") and "infeasible margin -" in outputs[1]
