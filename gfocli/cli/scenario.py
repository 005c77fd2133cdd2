"""``gfo scenario contacts``: where the scenario's contacts are, placed ones included (``at: surface``), as
YAML to paste over its ``contacts:`` block (freezing the placement)."""

from __future__ import annotations

from pathlib import Path

import click

from .common import SCENARIO, echo_json, set_option
from .group import GfoGroup


@click.group(
    cls=GfoGroup,
    epilog="""\b
Examples:
  gfo scenario contacts scenarios/allegro-pinch.yaml""",
)
def scenario() -> None:
    """Look into a scenario."""


@scenario.command(
    "contacts",
    short_help="The contacts' offsets and normals (placed ones as placed), as YAML to paste.",
    epilog="""\b
Examples:
  gfo scenario contacts scenarios/allegro-pinch.yaml
  gfo scenario contacts scenarios/allegro-pinch.yaml --set 'contacts[0].at={surface: true, step: 40}'
  gfo scenario contacts my-grasp.yaml --json""",
)
@click.argument("scenario_file", metavar="SCENARIO", type=SCENARIO)
@set_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of YAML.")
def contacts(scenario_file: Path, overrides: tuple[str, ...], as_json: bool) -> None:
    """Print the contacts of SCENARIO with their offsets and normals in their frames; a contact placed from
    geometry (at: surface) as placed at its reference step. Pasted over the scenario's contacts: block,
    the YAML freezes the placement (the same numbers to the last bit)."""
    from ..build.builder import ProblemBuilder
    from ..build.placement import frozen_contacts
    from ..inputs import load_scenario

    sc = load_scenario(scenario_file, overrides)
    builder = ProblemBuilder(sc, check_rank=False)
    if as_json:
        echo_json({"contacts": [
            {"name": p.name, "frame": p.frame, "link": p.link, "geometry": p.geometry, "step": p.step,
             "time": p.time, "offset": p.offset.tolist(), "normal": p.normal.tolist(),
             "point_object": p.point_object.tolist(), "link_gap": p.link_gap} for p in builder.placements
        ]})
        return
    click.echo(f"# gfo scenario contacts {scenario_file}")
    if not builder.placements:
        click.echo("# no contact is placed from geometry (at: surface): the contacts as given")
    for p in builder.placements:
        click.echo(f"# {p.line()}")
    click.echo("# paste over the scenario's contacts: block to freeze the placement")
    for line in frozen_contacts(builder.scenario.contacts, builder.placements):
        click.echo(line)


__all__ = ["scenario"]
