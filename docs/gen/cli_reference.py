"""CLI reference (Markdown) generated from the click commands of ``eeso.cli``.

Each command's page section is its own ``--help`` text (so the reference cannot drift from
the program), followed by a table of its options.
"""

from __future__ import annotations

import click


def _commands(group: click.Group, ctx: click.Context) -> list[tuple[click.Context, click.Command]]:
    out: list[tuple[click.Context, click.Command]] = []
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        if cmd is None or cmd.hidden:
            continue
        sub = click.Context(cmd, info_name=name, parent=ctx)
        out.append((sub, cmd))
        if isinstance(cmd, click.Group):
            out += _commands(cmd, sub)
    return out


def _option_rows(cmd: click.Command, ctx: click.Context) -> list[str]:
    rows = []
    for param in cmd.get_params(ctx):
        record = param.get_help_record(ctx)
        if record is None:
            continue
        names, text = record
        cell = text.replace("|", "\\|")
        rows.append(f"| `{names}` | {cell} |")
    return rows


def cli_markdown(root: click.Group, prog: str = "eeso") -> str:
    """The CLI reference page.

    Parameters
    ----------
    root : click.Group
        The top-level command group (``eeso.cli.cli``).
    prog : str, default "eeso"
        The program name shown in usage lines.

    Returns
    -------
    str
        Markdown: the group's help, then one section per (sub)command with its ``--help``
        text and a table of its options.
    """
    ctx = click.Context(root, info_name=prog, terminal_width=100, max_content_width=100)
    lines = [
        "# CLI reference",
        "",
        "Generated from the commands' own `--help` when the site is built.",
        "",
        "```text",
        root.get_help(ctx),
        "```",
        "",
    ]
    for sub, cmd in _commands(root, ctx):
        lines += [f"## `{sub.command_path}`", "", "```text", cmd.get_help(sub), "```", ""]
        rows = _option_rows(cmd, sub)
        if rows:
            lines += ["| option | meaning |", "|---|---|", *rows, ""]
    return "\n".join(lines)


__all__ = ["cli_markdown"]
