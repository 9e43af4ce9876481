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

from ..errors import SoftlandingError


def _fail(msg: str, code: int = 2):
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


def friendly(func):
    """Turn softlanding's own errors (and bad files) into one line on stderr and exit code 2."""

    @wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except SoftlandingError as exc:
            _fail(str(exc))
        except FileNotFoundError as exc:
            _fail(f"{exc.filename}: no such file")
        except (IsADirectoryError, PermissionError) as exc:
            _fail(f"{exc.filename}: {exc.strerror}")

    return wrapper


def _load(actuator: str, overrides: Optional[List[str]]):
    from ..model import load_actuator, parse_override

    params = load_actuator(actuator)
    if overrides:
        kv = dict(parse_override(s) for s in overrides)
        params = params.with_overrides(**kv)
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
