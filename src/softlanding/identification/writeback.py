"""Fitted parameters written into an actuator file, with the record of the fit.

``softlanding identify gap|core --out FILE`` writes the parameters of a converged fit into the
actuator TOML file (every other field and comment kept,
:func:`softlanding.model.parameters.update_actuator_file`) and records under ``[identification.gap]`` / ``[identification.core_fk]``, ``[identification.core_ja]``
what was fitted, from which data file (its name and SHA-256), the fit error and each parameter's
standard deviation. A fit that did not converge is never written, and neither is a fit over a file
that describes another valve than the one the fit used.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
import os
from pathlib import Path
from typing import Any, Mapping

from ..model import FIELD_INFO
from ..model.parameters import read_actuator_table, update_actuator_file
from . import IdentificationError

__all__ = ["file_sha256", "gap_fit_entry", "core_fit_entry", "check_gap_covers_stroke", "check_same_valve", "write_fit"]

#: Relative difference above which a known field of the ``--out`` file counts as another valve.
SAME_VALVE_RTOL = 1e-9


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 (hex) of a data file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def _data_entry(path) -> dict:
    p = Path(path)
    return {"data": p.name, "data_sha256": file_sha256(p), "fitted_at": _now()}


def gap_fit_entry(fit, data_path) -> tuple[dict, dict, dict]:
    """``(values, [identification.gap] table, [source] notes)`` of a converged gap fit (2.94)-(2.97).

    Raises
    ------
    IdentificationError
        If the fit did not converge or a standard deviation is not finite.
    """
    if not fit.converged:
        raise IdentificationError(f"the gap fit did not converge ({fit.message}); nothing written")
    bad = [k for k, s in fit.std.items() if not math.isfinite(s)]
    if bad:
        raise IdentificationError(
            f"the gap fit leaves {', '.join(bad)} undetermined (infinite standard deviation); "
            f"nothing written; check the table covers the stroke"
        )
    entry = {
        "command": "identify gap",
        "equation": "(2.30), fit (2.94)-(2.97)",
        "fitted": list(fit.parameters),
        **_data_entry(data_path),
        "converged": True,
        "message": fit.message,
        "nrmse_reluctance": fit.nrmse_reluctance,
        "nrmse_derivative": fit.nrmse_derivative,
        "std": dict(fit.std),
    }
    notes = {
        k: f"identify gap from {Path(data_path).name} (sha256 {entry['data_sha256'][:12]}), "
        f"std {fit.std[k]:.3g} {FIELD_INFO[k].unit}"
        for k in fit.parameters
    }
    return dict(fit.parameters), entry, notes


def core_fit_entry(fit, data_path, *, position: float, known_from: str) -> tuple[dict, dict, dict]:
    """``(values, [identification.core] table, [source] notes)`` of a converged core fit (2.98)-(2.100).

    Raises
    ------
    IdentificationError
        If the fit did not converge, sits on a bound or has no parameters.
    """
    if not fit.converged or fit.at_bounds or fit.parameters is None:
        raise IdentificationError(
            f"the RAM-{fit.model.upper()} core fit did not converge ({fit.message}); nothing written"
        )
    e = fit.errors
    entry = {
        "command": f"identify core --model {fit.model}",
        "model": fit.model,
        "equation": "(2.98)-(2.100)",
        "fitted": list(fit.parameters),
        **_data_entry(data_path),
        "position": float(position),
        "known_parameters_from": str(known_from),
        "converged": True,
        "message": fit.message,
        "wnrmse_flux": float(e["wNRMSE_flux"]),
        "wnrmse_current": float(e["wNRMSE_current"]),
        "covariance_inflation": float(fit.inflation),
        "std": {k: float(fit.std[k]) for k in fit.parameters},
        "ci95_low": {k: float(fit.ci95[k][0]) for k in fit.parameters},
        "ci95_high": {k: float(fit.ci95[k][1]) for k in fit.parameters},
    }
    notes = {
        k: f"identify core --model {fit.model} from {Path(data_path).name} "
        f"(sha256 {entry['data_sha256'][:12]}), std {fit.std[k]:.3g} {FIELD_INFO[k].unit}"
        for k in fit.parameters
    }
    return dict(fit.parameters), entry, notes


def check_gap_covers_stroke(position, z_min: float | None, z_max: float | None, *, margin: float = 0.1) -> None:
    """Refuse a gap table that does not cover the actuator's stroke (the fit would extrapolate).

    ``margin``: the part of the stroke at either end the table may leave out (0.1 = 10 %).
    """
    if z_min is None or z_max is None:
        return
    lo, hi = float(min(position)), float(max(position))
    stroke = z_max - z_min
    if lo > z_min + margin * stroke or hi < z_max - margin * stroke:
        raise IdentificationError(
            f"the gap table covers z = {lo:g} .. {hi:g} m but the actuator's stroke is z_min = {z_min:g} .. "
            f"z_max = {z_max:g} m: the table is of another valve or too short; nothing written"
        )


def check_same_valve(used: Mapping[str, Any], target: Mapping[str, Any], fitted, *, label: str) -> None:
    """Refuse to write a fit into ``target`` (the ``--out`` file's fields) when a known field that the
    fit used (``used``) has another value there: the record is then not of that file's valve."""
    for key, value in used.items():
        if key in fitted or key not in FIELD_INFO or key not in target or value is None:
            continue
        other = target[key]
        if not math.isclose(float(value), float(other), rel_tol=SAME_VALVE_RTOL, abs_tol=0.0):
            unit = FIELD_INFO[key].unit
            raise IdentificationError(
                f"{label}: {key} = {other:g} {unit} there, but the fit used {key} = {value:g} {unit}: the record is "
                f"not of that file's valve; nothing written (give the same --actuator and --out, or fix {key})"
            )


def write_fit(
    out,
    values: Mapping[str, float],
    entry_key: str,
    entry: Mapping[str, Any],
    notes: Mapping[str, str],
    *,
    base_text: str | None,
    used: Mapping[str, Any] | None = None,
) -> Path:
    """Write a converged fit into ``out`` (an update if the file exists, else ``base_text``)."""
    out = Path(out)
    if out.exists() and used is not None:
        target, _ = read_actuator_table(out)
        check_same_valve(used, target, set(values), label=str(out))
    return update_actuator_file(out, values, base_text=base_text, record=(entry_key, dict(entry)), notes=notes)
