"""``softlanding actuators``: the built-in presets, and one parameter set with symbols and units."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .common import _echo_json, _load, friendly, set_option

actuators_app = typer.Typer(
    help="List the built-in actuator presets, or show one with units.", invoke_without_command=True
)


@actuators_app.callback()
@friendly
def actuators_list(
    ctx: typer.Context, as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table.")
):
    """List the built-in presets (named after the thesis tables)."""
    if ctx.invoked_subcommand is not None:
        return
    from ..model import list_presets

    rows = list_presets()
    if as_json:
        _echo_json([{"name": n, "description": d} for n, d in rows])
        return
    width = max(len(n) for n, _ in rows)
    for n, d in rows:
        typer.echo(f"{n:<{width}}  {d.splitlines()[0] if d else ''}")


@actuators_app.command("show")
@friendly
def actuators_show(
    name: str = typer.Argument(..., metavar="NAME_OR_FILE", help="Preset name or TOML file."),
    set_: Optional[List[str]] = set_option(),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
):
    """Print one parameter set with symbols and SI units."""
    p = _load(name, set_)
    if as_json:
        _echo_json(p.as_dict())
        return
    typer.echo(f"{p.name}: {p.description}")
    rows = p.describe()
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(str(r[1])) for r in rows)
    w2 = max(len(str(r[2])) for r in rows)
    for field, symbol, long_name, value, unit in rows:
        v = "-" if value is None else f"{value:.6g}"
        typer.echo(f"  {field:<{w0}}  {symbol:<{w1}}  {long_name:<{w2}}  {v:>12} {unit}")
    if p.core_parts:
        from ..model.parameters import CORE_PART_FIELD_INFO

        typer.echo(
            f"  core of {len(p.core_parts)} parts in series (2.11), numbered K as in --set core_parts.K.FIELD=VALUE:"
        )
        for j, part in enumerate(p.core_parts, 1):
            cells = ", ".join(
                f"{k} = {v:.6g} {CORE_PART_FIELD_INFO[k].unit}" for k, v in part.as_dict().items() if k != "name"
            )
            typer.echo(f"    {j} {part.name or '-'}: {cells}")


@actuators_app.command("new")
@friendly
def actuators_new(
    out: Path = typer.Option(..., "--out", help="The TOML file to write (not overwritten)."),
    name: Optional[str] = typer.Option(None, "--name", help="Actuator name (default: the file stem)."),
    description: str = typer.Option("", "--description", help="Free-text description."),
    force: bool = typer.Option(False, "--force", help="Replace an existing file."),
):
    """Write an actuator template: every field with unit, symbol, equation and the models that need it."""
    from ..errors import ParameterError
    from ..model.parameters import actuator_template

    if out.exists() and not force:
        raise ParameterError(f"{out} exists; choose another --out or give --force to replace it")
    text = actuator_template(name or out.stem or "my-valve", description)
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"{out}: cannot write ({exc.strerror})") from None
    typer.echo(
        f"wrote {out}: uncomment and fill the REQUIRED fields (SI units); 'softlanding actuators show {out}' checks it"
    )
