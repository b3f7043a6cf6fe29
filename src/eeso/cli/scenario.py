"""``eeso scenario show``: the default or a resolved scenario as TOML, on stdout."""

from __future__ import annotations

import click

from eeso import __version__
from eeso.cli.common import scenario_from_cli, scenario_options
from eeso.cli.provenance import command_line
from eeso.scenario.toml import resolved_scenario, to_toml


@click.group("scenario")
def scenario_group() -> None:
    """Scenario files: print the default or a resolved scenario as TOML."""


@scenario_group.command("show")
@scenario_options
def show(scenario: str | None, sets: tuple[str, ...]) -> None:
    """Print SCENARIO (default: the paper scenario) with the --set overrides as TOML.

    Every value a run of it uses is written out, defaults included, as in the scenario.toml
    that eeso run --out writes (the same tables and values; only the comment lines at the
    top differ), so it loads back to the same scenario. A start for a file of your own:

    \b
        eeso scenario show --set robot.l=0.8 > my_robot.toml
        eeso run my_robot.toml

    A value the scenario refuses prints one line naming the key on stderr and exits with
    status 2; nothing is printed on stdout then.
    """  # noqa: D301 - click's \b (no rewrap) marker is the escape itself
    sc = scenario_from_cli(scenario, sets)
    head = (
        f"scenario resolved by eeso {__version__}\ncommand: {command_line()}\n"
        "every value a run of it uses, defaults included; run it with: eeso run FILE.toml"
    )
    click.echo(to_toml(resolved_scenario(sc), head), nl=False)


__all__ = ["scenario_group", "show"]
