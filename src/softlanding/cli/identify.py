"""CLI: identification (Sections 2.4.2, 2.5): ``identify gap|core|flux|synthetic``,
``identifiability``, ``compare-models``. Heavy imports happen inside the commands."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import _echo_json, _load, actuator_option, friendly, set_option
from .progress import progress_bar, quiet_option

identify_app = typer.Typer(
    help="Fit model parameters to measured or synthetic records (Section 2.5).", no_args_is_help=True
)


@identify_app.command("gap")
@friendly
def identify_gap(
    data: str = typer.Option(..., "--data", help="CSV: position [m],reluctance [1/H],derivative [1/(H m)]"),
    actuator: Optional[str] = actuator_option(
        None, "checks that the table covers its stroke and is the base of a new --out file"
    ),
    out: Optional[Path] = typer.Option(
        None,
        "--out",
        help="Write R_g0, dR_g0, k1, k2 into this actuator "
        "TOML file (an update: every other field and comment is kept).",
    ),
    as_json: bool = typer.Option(False, "--json"),
):
    """Fit R_g0, R_g0', k1, k2 of (2.30) to a gap table, (2.94)-(2.97); --out writes them into an actuator file."""
    from ..identification.gap import fit_gap
    from ..identification.synthetic import read_gap_table_csv

    table = read_gap_table_csv(data)
    fit = fit_gap(table)
    d = fit.as_dict()
    written = None
    if out is not None:
        written = _write_gap(fit, table, data, actuator, out)
        d["written"] = str(written)
    if as_json:
        _echo_json(d)
        return
    for k, v in d["parameters"].items():
        typer.echo(f"{k:6s} = {v['value']:.5g} ± {v['std']:.2g} {v['unit']}")
    thesis = " (thesis, Table 2.3 fit: 0.436 %, 0.226 %)" if actuator is None or not Path(actuator).is_file() else ""
    typer.echo(
        f"NRMSE R_g = {100 * fit.nrmse_reluctance:.3f} %, NRMSE R_g' = {100 * fit.nrmse_derivative:.3f} %" + thesis
    )
    if not fit.converged:
        typer.echo(f"warning: not converged: {fit.message}", err=True)
    if written is not None:
        typer.echo(f"wrote R_g0, dR_g0, k1, k2 into {written} ([identification.gap] records the fit)")


def _base(actuator: Optional[str]):
    """(known fields, TOML text) of ``--actuator`` (a possibly incomplete file or a preset)."""
    from ..model.parameters import actuator_text, read_actuator_table

    if actuator is None:
        return {}, None
    if Path(actuator).is_file():
        return read_actuator_table(actuator)[0], actuator_text(actuator)
    return _load(actuator, None).as_dict(), actuator_text(actuator)


def _write_gap(fit, table, data, actuator, out):
    from ..identification.writeback import check_gap_covers_stroke, gap_fit_entry, write_fit
    from ..model.parameters import read_actuator_table

    known, base_text = _base(actuator)
    target = read_actuator_table(out)[0] if out.exists() else known
    for fields in (known, target):
        check_gap_covers_stroke(table.position, fields.get("z_min"), fields.get("z_max"))
    values, entry, notes = gap_fit_entry(fit, data)
    return write_fit(out, values, "gap", entry, notes, base_text=base_text, used=known or None)


@identify_app.command("core")
@friendly
def identify_core(
    data: str = typer.Option(..., "--data", help="record (.csv or .h5), armature held at one position"),
    model: str = typer.Option("ja", "--model", help="fk | ja"),
    actuator: str = actuator_option(
        "thesis-table-2.2", "default thesis-table-2.2; the known (non-core) fields of the valve"
    ),
    override: Optional[list[str]] = set_option(),
    position: Optional[float] = typer.Option(None, "--position", help="armature position [m]"),
    resistance: str = typer.Option(
        "actuator",
        "--resistance",
        help="coil resistance of the fit: 'actuator' (its R) or 'record' "
        "(R estimated from the record's voltage and current, written "
        "with --out; the coil's R at the record's temperature)",
    ),
    starts: int = typer.Option(3, "--starts"),
    max_nfev: int = typer.Option(60, "--max-nfev"),
    out: Optional[Path] = typer.Option(
        None,
        "--out",
        help="Write the fitted core parameters into this "
        "actuator TOML file (an update: every other field and comment "
        "is kept); refused unless the fit converged.",
    ),
    as_json: bool = typer.Option(False, "--json"),
    plot: Optional[str] = typer.Option(None, "--plot", help="write the ι-φ loop figure here"),
):
    """Fit the core parameters (2.98)-(2.100) to a record of the Section 2.5.2 protocol."""
    from ..identification import IdentificationError
    from ..identification.core import fit_core
    from ..identification.flux import estimate_flux
    from ..records import read_record

    if model not in ("fk", "ja"):
        raise IdentificationError(f"--model {model!r}: use fk or ja")
    if resistance not in ("actuator", "record"):
        raise IdentificationError(f"--resistance {resistance!r}: use actuator or record")
    act = _core_actuator(actuator, override, model)
    rec = read_record(data)
    held = rec.require_fixed_position()
    rec.validate_for_identification()
    flux = estimate_flux(rec, N=act.N)
    if resistance == "record":
        act = act.with_overrides(R=flux.resistance)
    fit = fit_core(rec, act, model, flux=flux, position=position, n_starts=starts, max_nfev=max_nfev)
    if plot:
        from ..plotting.identification import plot_hysteresis_loops

        plot_hysteresis_loops({model: fit}, {model: fit.loop(rec, act, flux=flux)}, plot)
    d = fit.as_dict()
    written = None
    if out is not None:
        from ..identification.writeback import core_fit_entry, write_fit

        z = position if position is not None else (held if held is not None else act.z_min)
        values, entry, notes = core_fit_entry(fit, data, position=z, known_from=actuator)
        if resistance == "record":
            values["R"] = float(flux.resistance)
            entry["R_from_record"] = float(flux.resistance)
            entry["R_std"] = float(flux.resistance_std)
            notes["R"] = (
                f"estimated from {Path(data).name} by identify core --resistance record, "
                f"std {flux.resistance_std:.3g} Ohm"
            )
        used = {k: v for k, v in act.as_dict().items() if k not in ("name", "description")}
        written = write_fit(out, values, f"core_{model}", entry, notes, base_text=_base(actuator)[1], used=used)
        d["written"] = str(written)
    if as_json:
        _echo_json(d)
        return
    if resistance == "record":
        typer.echo(f"R        = {flux.resistance:.5g} ± {flux.resistance_std:.2g} Ohm  (estimated from the record)")
    for k, v in d["parameters"].items():
        lo, hi = v["ci95"]
        typer.echo(f"{k:8s} = {v['value']:.5g} {v['unit']}  (95 % CI {lo:.4g} .. {hi:.4g})")
    e = fit.errors
    typer.echo(f"wNRMSE flux = {100 * e['wNRMSE_flux']:.3f} %, current = {100 * e['wNRMSE_current']:.3f} %")
    if "noise_floor" in e:
        typer.echo(
            f"noise floor: flux {100 * e['noise_floor']['wNRMSE_flux']:.3f} %, current "
            f"{100 * e['noise_floor']['wNRMSE_current']:.3f} %"
        )
    if written is not None:
        typer.echo(f"wrote {', '.join(fit.parameters)} into {written} ([identification.core_{model}] records the fit)")


def _core_actuator(actuator: str, override, model: str):
    """The known parameters of a core fit: ``--actuator`` whose core of ``model`` may be missing.

    A file without the fitted core fields (a template after ``identify gap``) gets start values in
    the middle of the fit's bounds; RAM-JA still needs the core geometry ``l_c``, ``A_c``.
    """
    from ..errors import ParameterError
    from ..identification.core import BOUNDS, LINEAR, PARAMS
    from ..model import ActuatorParameters, FIELD_INFO, parse_overrides
    from ..model.parameters import read_actuator_table
    from .common import needed_by

    if not Path(actuator).is_file():
        return _load(actuator, override)
    try:
        values, _ = read_actuator_table(actuator)
        overrides = parse_overrides(override)  # core-part fields (core_parts.K.FIELD) apply to the parts
        part_overrides = {k: overrides.pop(k) for k in list(overrides) if k.startswith("core_parts.")}
        values.update(overrides)
        if model == "ja":
            for key in ("l_c", "A_c"):
                if key not in values:
                    info = FIELD_INFO[key]
                    err = ParameterError(
                        f"{actuator}: {key} [{info.unit}] ({info.long_name}, {info.equation}) is "
                        f"missing: the RAM-JA core fit needs the core geometry l_c, A_c; add it"
                    )
                    err.field = key
                    raise err
        fitted = PARAMS[model]
        if not any(k in values for k in fitted):
            for k in fitted:
                lo, hi = BOUNDS[model][k]
                values[k] = 0.5 * (lo + hi) if k in LINEAR else (lo * hi) ** 0.5
        values.setdefault("name", Path(actuator).stem)
        return ActuatorParameters.from_dict(values).with_overrides(**part_overrides)
    except ParameterError as exc:
        raise needed_by(exc) from None


@identify_app.command("flux")
@friendly
def identify_flux(
    data: str = typer.Option(..., "--data", help="record (.csv or .h5)"),
    actuator: str = typer.Option("thesis-table-2.2", "--actuator"),
    reference: str = typer.Option("auto", "--reference", help="auto | symmetric | start"),
    as_json: bool = typer.Option(False, "--json"),
):
    """Estimate R, the probe offset and λ(t) from v and ι; errors against the truth of synthetic records."""
    from ..identification.flux import estimate_flux, flux_estimation_error
    from ..records import read_record

    act = _load(actuator, None)
    rec = read_record(data).validate_for_identification()
    est = estimate_flux(rec, N=act.N, reference=reference)
    d = est.as_dict()
    if as_json:
        _echo_json(d)
        return
    typer.echo(
        f"R = {est.resistance:.5g} ± {est.resistance_std:.2g} Ohm, current offset = {1e3 * est.current_offset:.4g} mA"
    )
    kind = {
        "per block": f"linear in each of {est.correction_knots.size - 1} amplitude blocks",
        "linear": "one line over the record",
        "constant": "a constant (no periodicity pairs)",
    }[est.correction_kind]
    typer.echo(
        f"drift correction: {kind}, fitted to {est.n_known_states} known states; mean drift rate = "
        f"{est.drift_rate:.3g} V, offset = {est.offset:.3g} Wb ({est.reference} reference)"
    )
    typer.echo(
        f"max |lambda| = {abs(est.flux_linkage).max():.5g} Wb; remanence "
        + ", ".join(f"{k}: {v:.4g} Wb" for k, v in est.remanence.items())
    )
    if rec.truth:
        typer.echo(str(flux_estimation_error(est, rec)))


@identify_app.command("synthetic")
@friendly
def identify_synthetic(
    out: str = typer.Option(..., "--out", help="output file (.csv, .h5)"),
    kind: str = typer.Option("core", "--kind", help="core | gap"),
    model: str = typer.Option("gp", "--model", help="generator model fk | ja | gp"),
    actuator: str = typer.Option("thesis-table-2.2", "--actuator"),
    seed: int = typer.Option(0, "--seed"),
    noiseless: bool = typer.Option(False, "--noiseless"),
    amplitudes: Optional[str] = typer.Option(
        None, "--amplitudes", help="core: comma-separated voltage amplitudes [V] of the protocol (default 1,2,4,6,9)"
    ),
    core: str = typer.Option(
        "synthetic-valve",
        "--core",
        help="Preisach core of --model gp: synthetic-valve (RAM-GP's), "
        "synthetic-valve-gaussian (a core no fitted model contains) or "
        "synthetic-valve-coercive-interaction",
    ),
):
    """Write a documented synthetic record (Section 2.5.2 protocol) or FEM-like gap table."""
    from ..records import write_record
    from ..identification.synthetic import (
        NO_NOISE,
        ProbeNoise,
        generate_core_record,
        generate_gap_table,
        write_gap_table_csv,
    )

    if kind == "gap":
        write_gap_table_csv(out, generate_gap_table(seed=seed))
    else:
        from ..model.preisach import preisach_preset

        act = _load(actuator, None)
        pr = preisach_preset(core) if model == "gp" else None
        kw = {}
        if amplitudes is not None:
            from ..identification import IdentificationError

            try:
                kw["amplitudes"] = tuple(float(x) for x in amplitudes.split(","))
            except ValueError:
                raise IdentificationError(
                    f"--amplitudes {amplitudes!r}: give comma-separated volts, e.g. 4,8,16"
                ) from None
            if not kw["amplitudes"] or not all(0 < a < 1e4 for a in kw["amplitudes"]):
                raise IdentificationError(f"--amplitudes {amplitudes!r}: give positive volts, e.g. 4,8,16")
        rec = generate_core_record(
            act, model, seed=seed, noise=NO_NOISE if noiseless else ProbeNoise(), preisach=pr, **kw
        )
        write_record(out, rec)
    typer.echo(f"wrote {out}")


@friendly
def identifiability_cmd(
    model: str = typer.Option("fk", "--model", help="fk | ja"), as_json: bool = typer.Option(False, "--json")
):
    """Rank of the identifiability Jacobian (2.82)/(2.92) for the reduced and original forms (sympy)."""
    from ..identification import IdentificationError
    from ..identification.identifiability import identifiability

    if model not in ("fk", "ja"):
        raise IdentificationError(f"--model {model!r}: use fk or ja")
    res = [identifiability(model, f).as_dict() for f in ("reduced", "original")]
    if as_json:
        _echo_json(res)
        return
    for r in res:
        typer.echo(
            f"RAM-{model.upper()} {r['form']:8s}: rank {r['rank']} of {r['n_parameters']} -> "
            f"{'identifiable' if r['identifiable'] else 'NOT identifiable'} ({', '.join(r['parameters'])})"
        )


@friendly
def compare_models_cmd(
    as_json: bool = typer.Option(False, "--json"),
    plot: Optional[str] = typer.Option(None, "--plot"),
    quick: bool = typer.Option(False, "--quick", help="reduced protocol (seconds instead of minutes)"),
    seed: int = typer.Option(0, "--seed"),
    records: int = typer.Option(
        1,
        "--records",
        min=1,
        help="fit N records (seeds seed..seed+N-1, differing in probe noise) and print the JA/GP ratios per record",
    ),
    truth: str = typer.Option(
        "gp",
        "--truth",
        help="true core of the records: 'gp' (RAM-GP's valve core, "
        "synthetic-valve), 'gaussian' (a Gaussian-density "
        "Preisach core that none of the fitted models contains) or "
        "'coercive-interaction' (a non-factorized Preisach core)",
    ),
    quiet: bool = quiet_option(),
):
    """Fit RAM-FK/JA/GP to RAM-GP records (Table 2.5) and time the four-pulse run (Fig. 2.10)."""
    from ..thesis.chapter2 import compare_models_over_records, four_pulse_timing

    cores = {
        "gp": "synthetic-valve",
        "gaussian": "synthetic-valve-gaussian",
        "coercive-interaction": "synthetic-valve-coercive-interaction",
    }
    if truth not in cores:
        raise typer.BadParameter(f"--truth {truth!r}: use one of {', '.join(map(repr, cores))}", param_hint="--truth")
    with progress_bar("records fitted", unit="records", quiet=quiet or records == 1 or as_json) as bar:
        over = compare_models_over_records(
            range(seed, seed + records), quick=quick, plot=plot, progress=bar, preisach=cores[truth]
        )
    out = over["runs"][0]
    if records > 1:
        out["over_records"] = {"seeds": over["seeds"], "ratios": over["ratios"]}
    out["four_pulse_timing"] = four_pulse_timing(repeat=10 if quick else 50, interpreted_repeat=3 if quick else 10)
    if as_json:
        _echo_json(out)
        return
    typer.echo(
        f"records: {records} made with the {out['truth']['preisach']['name']} core "
        f"({out['truth']['preisach']['distribution']} Preisach density)"
    )
    typer.echo("model   wNRMSE_flux  wNRMSE_current   (thesis Table 2.5)")
    for m, row in out["table_2_5"].items():
        typer.echo(
            f"RAM-{m.upper()}  {row['wNRMSE_flux_percent']:8.3f} %  {row['wNRMSE_current_percent']:8.3f} %   "
            f"({row['thesis_percent'][0]} %, {row['thesis_percent'][1]} %)"
            + ("" if row["converged"] else "  [not converged]")
        )
    nf = out["noise_floor_percent"]
    typer.echo(
        f"noise floor: {nf.get('wNRMSE_flux', float('nan')):.3f} %, {nf.get('wNRMSE_current', float('nan')):.3f} %"
    )
    tm = out["four_pulse_timing"]

    def label(m):
        return "RAM-GP-quad" if m == "gp_quadrature" else f"RAM-{m.upper()}"

    models = ("fk", "ja", "gp", "gp_quadrature")
    typer.echo(
        "four-pulse run: "
        + ", ".join(f"{label(m)} {tm[m]['median_ms']:.3f} ms (MATLAB {tm[m]['thesis_matlab_ms']} ms)" for m in models)
        + f" (GP/JA {tm['ratio_gp_over_ja']:.2f}, GP-quad/JA {tm['ratio_gp_quadrature_over_ja']:.2f})"
    )
    it = tm.get("interpreted")
    if it:
        typer.echo(
            "four-pulse run, scipy RK45 at ode45 tolerances: "
            + ", ".join(f"{label(m)} {it[m]['median_ms']:.1f} ms" for m in models)
            + f" (GP/JA {it['ratio_gp_over_ja']:.2f}, GP-quad/JA {it['ratio_gp_quadrature_over_ja']:.2f})"
        )
    typer.echo(
        "RAM-GP-quad: the coercive-interaction core, branch integrals by quadrature at every step "
        "(the thesis' GPM); RAM-GP: closed-form Lorentzian"
    )
    if records > 1:
        for key, v in over["ratios"].items():
            typer.echo(
                f"{key}: median {v['median']:.3f}, worst {v['worst']:.3f} over {records} records "
                f"({', '.join(f'{x:.2f}' for x in v['per_record'])})"
            )
