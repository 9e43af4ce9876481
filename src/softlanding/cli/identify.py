"""CLI: identification (Sections 2.4.2, 2.5): ``identify gap|core|flux|synthetic``,
``identifiability``, ``compare-models``. Heavy imports happen inside the commands."""

from __future__ import annotations

from typing import Optional

import typer

from .common import _echo_json, _load, friendly

identify_app = typer.Typer(help="Fit model parameters to measured or synthetic records (Section 2.5).",
                           no_args_is_help=True)


@identify_app.command("gap")
@friendly
def identify_gap(data: str = typer.Option(..., "--data", help="CSV: position [m],reluctance [1/H],derivative [1/(H m)]"),
                 as_json: bool = typer.Option(False, "--json")):
    """Fit R_g0, R_g0', k1, k2 of (2.30) to a gap table, (2.94)-(2.97)."""
    from ..identification.gap import fit_gap
    from ..identification.synthetic import read_gap_table_csv

    fit = fit_gap(read_gap_table_csv(data))
    d = fit.as_dict()
    if as_json:
        _echo_json(d)
        return
    for k, v in d["parameters"].items():
        typer.echo(f"{k:6s} = {v['value']:.5g} ± {v['std']:.2g} {v['unit']}")
    typer.echo(f"NRMSE R_g = {100 * fit.nrmse_reluctance:.3f} %, NRMSE R_g' = {100 * fit.nrmse_derivative:.3f} % "
               "(thesis: 0.436 %, 0.226 %)")
    if not fit.converged:
        typer.echo(f"warning: not converged: {fit.message}", err=True)


@identify_app.command("core")
@friendly
def identify_core(data: str = typer.Option(..., "--data", help="record (.csv or .h5), armature held at one position"),
                  model: str = typer.Option("ja", "--model", help="fk | ja"),
                  actuator: str = typer.Option("thesis-table-2.2", "--actuator"),
                  override: Optional[list[str]] = typer.Option(None, "--set"),
                  position: Optional[float] = typer.Option(None, "--position", help="armature position [m]"),
                  starts: int = typer.Option(3, "--starts"),
                  max_nfev: int = typer.Option(60, "--max-nfev"),
                  as_json: bool = typer.Option(False, "--json"),
                  plot: Optional[str] = typer.Option(None, "--plot", help="write the ι-φ loop figure here")):
    """Fit the core parameters (2.98)-(2.100) to a record of the Section 2.5.2 protocol."""
    from ..identification import IdentificationError
    from ..identification.core import fit_core
    from ..identification.flux import estimate_flux
    from ..records import read_record

    if model not in ("fk", "ja"):
        raise IdentificationError(f"--model {model!r}: use fk or ja")
    act = _load(actuator, override)
    rec = read_record(data)
    rec.require_fixed_position()
    rec.validate_for_identification()
    flux = estimate_flux(rec, N=act.N)
    fit = fit_core(rec, act, model, flux=flux, position=position, n_starts=starts, max_nfev=max_nfev)
    if plot:
        from ..plotting.identification import plot_hysteresis_loops

        plot_hysteresis_loops({model: fit}, {model: fit.loop(rec, act, flux=flux)}, plot)
    d = fit.as_dict()
    if as_json:
        _echo_json(d)
        return
    for k, v in d["parameters"].items():
        lo, hi = v["ci95"]
        typer.echo(f"{k:8s} = {v['value']:.5g} {v['unit']}  (95 % CI {lo:.4g} .. {hi:.4g})")
    e = fit.errors
    typer.echo(f"wNRMSE flux = {100 * e['wNRMSE_flux']:.3f} %, current = {100 * e['wNRMSE_current']:.3f} %")
    if "noise_floor" in e:
        typer.echo(f"noise floor: flux {100 * e['noise_floor']['wNRMSE_flux']:.3f} %, current "
                   f"{100 * e['noise_floor']['wNRMSE_current']:.3f} %")


@identify_app.command("flux")
@friendly
def identify_flux(data: str = typer.Option(..., "--data", help="record (.csv or .h5)"),
                  actuator: str = typer.Option("thesis-table-2.2", "--actuator"),
                  reference: str = typer.Option("auto", "--reference", help="auto | symmetric | start"),
                  as_json: bool = typer.Option(False, "--json")):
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
    typer.echo(f"R = {est.resistance:.5g} ± {est.resistance_std:.2g} Ohm, current offset = {1e3 * est.current_offset:.4g} mA")
    kind = {"per block": f"linear in each of {est.correction_knots.size - 1} amplitude blocks",
            "linear": "one line over the record", "constant": "a constant (no periodicity pairs)"}[est.correction_kind]
    typer.echo(f"drift correction: {kind}, fitted to {est.n_known_states} known states; mean drift rate = "
               f"{est.drift_rate:.3g} V, offset = {est.offset:.3g} Wb ({est.reference} reference)")
    typer.echo(f"max |lambda| = {abs(est.flux_linkage).max():.5g} Wb; remanence " +
               ", ".join(f"{k}: {v:.4g} Wb" for k, v in est.remanence.items()))
    if rec.truth:
        typer.echo(str(flux_estimation_error(est, rec)))


@identify_app.command("synthetic")
@friendly
def identify_synthetic(out: str = typer.Option(..., "--out", help="output file (.csv, .h5)"),
                       kind: str = typer.Option("core", "--kind", help="core | gap"),
                       model: str = typer.Option("gp", "--model", help="generator model fk | ja | gp"),
                       actuator: str = typer.Option("thesis-table-2.2", "--actuator"),
                       seed: int = typer.Option(0, "--seed"),
                       noiseless: bool = typer.Option(False, "--noiseless"),
                       core: str = typer.Option("synthetic-valve", "--core",
                                                help="Preisach core of --model gp: synthetic-valve (RAM-GP's), "
                                                     "synthetic-valve-gaussian (a core no fitted model contains) or "
                                                     "synthetic-valve-coercive-interaction")):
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
        rec = generate_core_record(act, model, seed=seed, noise=NO_NOISE if noiseless else ProbeNoise(), preisach=pr)
        write_record(out, rec)
    typer.echo(f"wrote {out}")


@friendly
def identifiability_cmd(model: str = typer.Option("fk", "--model", help="fk | ja"),
                        as_json: bool = typer.Option(False, "--json")):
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
        typer.echo(f"RAM-{model.upper()} {r['form']:8s}: rank {r['rank']} of {r['n_parameters']} -> "
                   f"{'identifiable' if r['identifiable'] else 'NOT identifiable'} ({', '.join(r['parameters'])})")


@friendly
def compare_models_cmd(as_json: bool = typer.Option(False, "--json"),
                       plot: Optional[str] = typer.Option(None, "--plot"),
                       quick: bool = typer.Option(False, "--quick", help="reduced protocol (seconds instead of minutes)"),
                       seed: int = typer.Option(0, "--seed"),
                       records: int = typer.Option(1, "--records", min=1,
                                                   help="fit N records (seeds seed..seed+N-1, differing in probe "
                                                        "noise) and print the JA/GP ratios per record"),
                       truth: str = typer.Option("gp", "--truth",
                                                 help="true core of the records: 'gp' (RAM-GP's valve core, "
                                                      "synthetic-valve), 'gaussian' (a Gaussian-density "
                                                      "Preisach core that none of the fitted models contains) or "
                                                      "'coercive-interaction' (a non-factorized Preisach core)")):
    """Fit RAM-FK/JA/GP to RAM-GP records (Table 2.5) and time the four-pulse run (Fig. 2.10)."""
    from ..thesis.chapter2 import compare_models_over_records, four_pulse_timing

    cores = {"gp": "synthetic-valve", "gaussian": "synthetic-valve-gaussian",
             "coercive-interaction": "synthetic-valve-coercive-interaction"}
    if truth not in cores:
        raise typer.BadParameter(f"--truth {truth!r}: use one of {', '.join(map(repr, cores))}", param_hint="--truth")
    over = compare_models_over_records(range(seed, seed + records), quick=quick, plot=plot,
                                       progress=records > 1 and not as_json, preisach=cores[truth])
    out = over["runs"][0]
    if records > 1:
        out["over_records"] = {"seeds": over["seeds"], "ratios": over["ratios"]}
    out["four_pulse_timing"] = four_pulse_timing(repeat=10 if quick else 50, interpreted_repeat=3 if quick else 10)
    if as_json:
        _echo_json(out)
        return
    typer.echo(f"records: {records} made with the {out['truth']['preisach']['name']} core "
               f"({out['truth']['preisach']['distribution']} Preisach density)")
    typer.echo("model   wNRMSE_flux  wNRMSE_current   (thesis Table 2.5)")
    for m, row in out["table_2_5"].items():
        typer.echo(f"RAM-{m.upper()}  {row['wNRMSE_flux_percent']:8.3f} %  {row['wNRMSE_current_percent']:8.3f} %   "
                   f"({row['thesis_percent'][0]} %, {row['thesis_percent'][1]} %)"
                   + ("" if row["converged"] else "  [not converged]"))
    nf = out["noise_floor_percent"]
    typer.echo(f"noise floor: {nf.get('wNRMSE_flux', float('nan')):.3f} %, {nf.get('wNRMSE_current', float('nan')):.3f} %")
    tm = out["four_pulse_timing"]

    def label(m):
        return "RAM-GP-quad" if m == "gp_quadrature" else f"RAM-{m.upper()}"

    models = ("fk", "ja", "gp", "gp_quadrature")
    typer.echo("four-pulse run: " + ", ".join(f"{label(m)} {tm[m]['median_ms']:.3f} ms (MATLAB {tm[m]['thesis_matlab_ms']} ms)"
                                          for m in models)
               + f" (GP/JA {tm['ratio_gp_over_ja']:.2f}, GP-quad/JA {tm['ratio_gp_quadrature_over_ja']:.2f})")
    it = tm.get("interpreted")
    if it:
        typer.echo("four-pulse run, scipy RK45 at ode45 tolerances: "
                   + ", ".join(f"{label(m)} {it[m]['median_ms']:.1f} ms" for m in models)
                   + f" (GP/JA {it['ratio_gp_over_ja']:.2f}, GP-quad/JA {it['ratio_gp_quadrature_over_ja']:.2f})")
    typer.echo("RAM-GP-quad: the coercive-interaction core, branch integrals by quadrature at every step "
               "(the thesis' GPM); RAM-GP: closed-form Lorentzian")
    if records > 1:
        for key, v in over["ratios"].items():
            typer.echo(f"{key}: median {v['median']:.3f}, worst {v['worst']:.3f} over {records} records "
                       f"({', '.join(f'{x:.2f}' for x in v['per_record'])})")
