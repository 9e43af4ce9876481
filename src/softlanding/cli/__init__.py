"""Command-line interface: ``softlanding --help``.

Every command prints human-readable tables by default, ``--json`` for scripts, and ``--plot FILE``
writes a figure. Errors in the input (parameter files, signals, options) end with exit code 2 and a
single line naming the field and the fix, never a traceback. One module per command group; this
package assembles them into :data:`app`.
"""

from __future__ import annotations

import sys

import typer

from .actuators import actuators_app
from .demo import demo
from .estimate import estimate_app
from .identify import compare_models_cmd, identifiability_cmd, identify_app
from .montecarlo import montecarlo_app
from .r2r import r2r_app
from .reproduce import reproduce
from .simulate import simulate
from .smc import smc_app
from .trajectory import trajectory
from .warmup import cold_cache_notice, warmup

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Soft-landing control of short-stroke single-coil reluctance actuators (solenoid valves, relays).",
)


def _print_version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"softlanding {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    ctx: typer.Context,
    version: bool = typer.Option(
        False, "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Soft-landing control of short-stroke single-coil reluctance actuators (solenoid valves, relays)."""
    cold_cache_notice(ctx.invoked_subcommand)


app.add_typer(actuators_app, name="actuators")
app.command("simulate")(simulate)
app.command("demo")(demo)
app.add_typer(smc_app, name="smc")
app.add_typer(montecarlo_app, name="montecarlo")
app.command("trajectory")(trajectory)
app.add_typer(estimate_app, name="estimate")
app.command("reproduce")(reproduce)
app.add_typer(r2r_app, name="r2r")
app.add_typer(identify_app, name="identify")
app.command("identifiability")(identifiability_cmd)
app.command("compare-models")(compare_models_cmd)
app.command("warmup")(warmup)

# help texts are plain text: the units in brackets ("[s]", "[m]") are not rich markup, which would
# swallow them ("Simulated time ."); set on every group, those added later included
app.rich_markup_mode = None
for _group in app.registered_groups:
    if _group.typer_instance is not None:
        _group.typer_instance.rich_markup_mode = None

__all__ = ["app", "main"]


def main():  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
