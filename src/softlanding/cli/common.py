"""Helpers shared by the ``softlanding`` command and its sub-command modules (``cli_*.py``).

They live here, not in :mod:`softlanding.cli`, so that a sub-command module can be imported on its
own without a circular import.
"""

from __future__ import annotations

import json
import math
from functools import wraps
from pathlib import Path
from typing import List, Optional

import typer

from ..errors import ParameterError, SoftlandingError


def _fail(msg: str, code: int = 2):
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


def friendly(func):
    """Turn softlanding's own errors (and bad files) into one line on stderr and exit code 2."""

    @wraps(func)
    def wrapper(*args, **kwargs):
        try:
            check_figure_options(kwargs)
            return func(*args, **kwargs)
        except SoftlandingError as exc:
            _fail(str(exc))
        except FileNotFoundError as exc:
            _fail(f"{exc.filename}: no such file")
        except (IsADirectoryError, PermissionError) as exc:
            _fail(f"{exc.filename}: {exc.strerror}")

    return wrapper


def check_figure_options(options: dict) -> None:
    """Refuse a figure path (any ``*plot*`` option) whose suffix matplotlib cannot write, before the
    command computes anything."""
    paths = {k: v for k, v in options.items() if "plot" in k and isinstance(v, (str, Path)) and str(v)}
    if not paths:
        return
    from matplotlib.figure import Figure

    known = Figure().canvas.get_supported_filetypes()
    for name, value in paths.items():
        suffix = Path(value).suffix.lower().lstrip(".")
        if suffix not in known:
            flag = "--" + name.replace("_", "-")
            raise ParameterError(
                f"{flag} {str(value)!r}: cannot write a figure of type "
                f"{'.' + suffix if suffix else '(no suffix)'}; end the name in .png, .svg or .pdf"
            )


def writable_folder(path: Path, flag: str) -> Path:
    """Create the output folder ``path`` and check that files can be written in it (before any work)."""
    import tempfile

    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ParameterError(
            f"{flag} {str(path)!r}: cannot write there ({exc.strerror or exc}); give a folder you can write to"
        ) from None
    return path


#: Help text of ``--actuator`` on every command that takes it.
ACTUATOR_HELP = "Actuator: a preset name (softlanding actuators) or a TOML file (softlanding actuators new --out FILE)"
#: Help text of ``--set`` on every command that takes it.
SET_HELP = (
    "Override an actuator field NAME=VALUE in SI units, e.g. --set z_max=1.4e-3, or a field of core part K "
    "(counted from 1), e.g. --set core_parts.2.mu_r=800 (repeatable)."
)


def actuator_option(default: Optional[str], default_text: Optional[str] = None):
    """The ``--actuator NAME_OR_FILE`` option (one definition, shared by every command).

    ``default`` is the preset used without the option (``None``: the command's own setting,
    described by ``default_text``).
    """
    what = default_text or (f"default {default}" if default else None)
    return typer.Option(
        default, "--actuator", "-a", metavar="NAME_OR_FILE", help=ACTUATOR_HELP + (f"; {what}." if what else ".")
    )


def set_option():
    """The ``--set NAME=VALUE`` option (one definition, shared by every command)."""
    return typer.Option(None, "--set", metavar="NAME=VALUE", help=SET_HELP)


def _command_path() -> str:
    """``softlanding GROUP COMMAND`` of the running command (typer keeps its own click context)."""
    import importlib

    for module in ("typer._click.globals", "click.globals"):
        try:
            ctx = importlib.import_module(module).get_current_context(silent=True)
        except (ImportError, AttributeError):
            continue
        if ctx is not None:
            return ctx.command_path
    return "softlanding"


def needed_by(exc: SoftlandingError) -> SoftlandingError:
    """The same error naming the command that needs the missing or invalid field."""
    from ..errors import ParameterError

    if not isinstance(exc, ParameterError) or getattr(exc, "field", None) is None:
        return exc
    new = ParameterError(f"{exc} (needed by '{_command_path()}')")
    new.field = exc.field  # type: ignore[attr-defined]
    return new


def _load(actuator: str, overrides: Optional[List[str]], *, require: tuple = (), core_parts: bool = False):
    """Load ``--actuator`` (preset or file) with the ``--set`` overrides applied.

    ``require``: model groups the command needs (``"fk"``, ``"ja"``, ``"supply"``); a missing or
    invalid field is reported with its unit and the command that needs it. ``core_parts``: whether
    the command takes a core of several parts (``[[actuator.core_parts]]``; else it is refused).
    """
    from ..model import apply_overrides, load_actuator

    try:
        params = apply_overrides(load_actuator(actuator), overrides)
        for group in require:
            params.require(group, core_parts=core_parts)
    except SoftlandingError as exc:
        raise needed_by(exc) from None
    return params


def json_clean(obj):
    """JSON-safe copy: numpy scalars and arrays to Python, non-finite floats to null (JSON has no
    NaN), paths to strings."""
    if isinstance(obj, dict):
        return {str(k): json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):
        try:
            return json_clean(obj.tolist())
        except (TypeError, ValueError):
            return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


def _echo_json(obj):
    typer.echo(json.dumps(json_clean(obj), indent=2, default=str))
