"""Chapter 2 studies: model comparison against the Preisach reference RAM-GP (Sections 2.5.2-2.5.3).

* :func:`compare_models` — records of the Section 2.5.2 protocol generated with RAM-GP
  (:data:`~softlanding.model.preisach.VALVE_PREISACH`, probe noise), flux estimated from v and ι,
  then RAM-FK, RAM-JA and RAM-GP itself fitted to them (2.98)-(2.100): the Table 2.5 metrics
  (thesis: FK 9.536 % / 11.752 %, JA 2.055 % / 3.218 %, GP 2.671 % / 2.104 %) and the noise floor;
  the Fig. 2.9-style ι-φ loops of the fitted models.
* :func:`four_pulse_timing` — the Fig. 2.10 four-pulse simulation for the three models in one run,
  timed on the compiled kernels and on the scipy reference path at ode45's default tolerances
  (thesis, MATLAB ode45: 14.37, 26.06, 209.37 ms).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from ..plotting.identification import plot_hysteresis_loops
from .published import THESIS_TABLE_2_5, THESIS_TIMING_MS


def four_pulse_signal():
    """6 V for 10 ms (does not move the armature), then three 24 V pulses of 10 ms (Fig. 2.10a)."""
    from ..sim import pulses

    return pulses([6.0, 24.0, 24.0, 24.0], [10e-3] * 4, base=0.0, gaps=[0.0, 10e-3, 15e-3, 15e-3], quantity="voltage")


#: MATLAB ode45's default tolerances (RelTol, AbsTol), with which the thesis timed its models
ODE45_DEFAULT_TOLERANCES = (1e-3, 1e-6)


def four_pulse_timing(
    actuator=None,
    preisach=None,
    repeat: int = 50,
    rtol: float = 1e-8,
    t_end: float = 0.1,
    interpreted_repeat: int = 5,
    quadrature_preisach="synthetic-valve-coercive-interaction",
):
    """Median wall time per four-pulse run for RAM-FK, RAM-JA and RAM-GP, in one run, on two paths.

    RAM-GP is timed twice: ``"gp"`` with ``preisach`` (default RAM-GP's closed-form Lorentzian) and
    ``"gp_quadrature"`` with ``quadrature_preisach`` (default the coercive-interaction core, whose
    branch integrals are evaluated by quadrature at every evaluation of the dynamics, as the thesis
    says of its GPM: "it requires numerical integration in each time step"; None: skip).

    * compiled: the compiled integrator (one for the three models) on validated inputs built once
      (:func:`softlanding.sim.integrator.integrate`, no Python-side preparation in the timed call),
      ``rtol``, ``repeat`` runs each;
    * ``"interpreted"``: the scipy reference simulator (:func:`softlanding.sim.reference.simulate_reference`:
      ``solve_ivp`` RK45, the Dormand-Prince pair of MATLAB's ode45, a Python right-hand side, one call per
      segment with terminal events) at ode45's default tolerances (:data:`ODE45_DEFAULT_TOLERANCES`),
      the setting of the thesis' 14.37 / 26.06 / 209.37 ms; ``interpreted_repeat`` runs each (0: skip).
    """
    from ..model import preset
    from ..model.preisach import preisach_preset
    from ..sim import integrator, layout
    from ..sim.reference import simulate_reference
    from ..sim.simulate import simulation_input

    valve = actuator or preset("thesis-table-2.2")
    pr = preisach_preset(preisach) if isinstance(preisach, str) else (preisach or preisach_preset())
    sig = four_pulse_signal()
    y0 = np.array([valve.z_max, 0.0, 0.0, 0.0])
    cores = {"gp": pr}
    if quadrature_preisach is not None:
        cores["gp_quadrature"] = (
            preisach_preset(quadrature_preisach) if isinstance(quadrature_preisach, str) else quadrature_preisach
        )
    # the validated kernel inputs are built once, so that the timed call is the compiled run itself
    inputs = {
        m: simulation_input(
            valve, sig, model=m, input="voltage", t_end=t_end, y0=y0, mech0=layout.MECH_UPPER, fixed=False, rtol=rtol
        )
        for m in ("fk", "ja")
    }
    for key, core in cores.items():
        inputs[key] = simulation_input(
            valve,
            sig,
            model="gp",
            input="voltage",
            t_end=t_end,
            y0=y0,
            mech0=layout.MECH_UPPER,
            fixed=False,
            rtol=rtol,
            preisach=core,
        )
    runs = {m: (lambda inp=inp: integrator.integrate(inp)) for m, inp in inputs.items()}

    def median_ms(fn, n):
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return 1e3 * statistics.median(ts)

    out = {}
    for m, fn in runs.items():
        res = fn()  # compile / warm
        out[m] = {
            "median_ms": median_ms(fn, repeat),
            "thesis_matlab_ms": THESIS_TIMING_MS["gp" if m in cores else m],
            "contacts": int(res.contacts.shape[0]),
            "rhs_evaluations": int(res.rhs_evaluations),
            "accepted_steps": int(res.accepted_steps),
        }
        if m in cores:
            out[m]["preisach"] = cores[m].name
            out[m]["distribution"] = cores[m].distribution
    out["ratio_gp_over_ja"] = out["gp"]["median_ms"] / out["ja"]["median_ms"]
    if "gp_quadrature" in out:
        out["ratio_gp_quadrature_over_ja"] = out["gp_quadrature"]["median_ms"] / out["ja"]["median_ms"]
    out["ratio_ja_over_fk"] = out["ja"]["median_ms"] / out["fk"]["median_ms"]
    if interpreted_repeat > 0:
        rt, at = ODE45_DEFAULT_TOLERANCES
        interp = {
            "settings": f"scipy solve_ivp RK45, Python right-hand side, rtol {rt:g}, atol {at:g} "
            "(MATLAB ode45 defaults)"
        }
        for m in ("fk", "ja", *cores):
            model = "gp" if m in cores else m
            kw = {"preisach": cores[m]} if m in cores else {}

            def fn(model=model, kw=kw):
                return simulate_reference(
                    valve,
                    model=model,
                    times=sig.times,
                    values=sig.values,
                    interpolation=sig.interpolation,
                    t_end=t_end,
                    initial_state=y0,
                    rtol=rt,
                    atol=at,
                    **kw,
                )

            ref = fn()
            interp[m] = {
                "median_ms": median_ms(fn, interpreted_repeat),
                "thesis_matlab_ms": THESIS_TIMING_MS[model],
                "contacts": len(ref["contacts"]),
                "rhs_evaluations": int(ref["n_rhs_evaluations"]),
            }
        interp["ratio_gp_over_ja"] = interp["gp"]["median_ms"] / interp["ja"]["median_ms"]
        if "gp_quadrature" in interp:
            interp["ratio_gp_quadrature_over_ja"] = interp["gp_quadrature"]["median_ms"] / interp["ja"]["median_ms"]
        interp["ratio_ja_over_fk"] = interp["ja"]["median_ms"] / interp["fk"]["median_ms"]
        out["interpreted"] = interp
    return out


def derive_valve_preisach(
    *, seed: int = 1, n_starts: int = 3, max_nfev: int = 80, start=None, distribution: str | None = None
):
    """Fit RAM-GP, mean-field coupling α_mf included, to a RAM-JA record of the full Section 2.5.2
    protocol with Table 2.4b (``thesis-table-2.2``): how :data:`~softlanding.model.preisach.VALVE_PREISACH`
    was obtained.

    Returns ``(PreisachParameters, CoreFit)``; ``start`` (a PreisachParameters) is the first start
    (default: the hand-chosen set M_s = 1.05e6 A/m, H_c = 180 A/m, σ = 120 A/m, M_rev = 2e5 A/m,
    H_rev = 1500 A/m, α_mf = 1e-4 used before the preset was derived); an α_mf of 0 starts at 1e-5.
    ``distribution`` (default: that of ``start``, else ``"lorentzian"``) chooses the density:
    ``"gaussian"`` gave :data:`~softlanding.model.preisach.VALVE_GAUSSIAN_CORE` and
    ``"coercive-interaction"`` :data:`~softlanding.model.preisach.VALVE_COERCIVE_INTERACTION`.
    """
    from dataclasses import replace

    from ..errors import SimulationError
    from ..identification.core import PARAMS, fit_core
    from ..identification.flux import estimate_flux
    from ..identification.synthetic import generate_core_record
    from ..model import preset
    from ..model.preisach import PreisachParameters

    valve = preset("thesis-table-2.2")
    if start is None:
        start = PreisachParameters(M_s=1.05e6, H_c=180.0, sigma=120.0, M_rev=2.0e5, H_rev=1500.0, alpha=1e-4)
    distribution = distribution or start.distribution
    start = replace(start, distribution=distribution)
    names = PARAMS["gp"]
    initial = {k: getattr(start, k) for k in names}
    initial["alpha"] = initial["alpha"] or 1e-5
    record = generate_core_record(valve, "ja", seed=seed)
    flux = estimate_flux(record, N=valve.N)
    fit = fit_core(
        record,
        valve,
        "gp",
        flux=flux,
        initial=initial,
        n_starts=n_starts,
        seed=seed,
        max_nfev=max_nfev,
        strict=False,
        preisach_base=start,
    )
    if not fit.converged or fit.at_bounds:
        raise SimulationError(
            f"RAM-GP fit to the RAM-JA record did not converge cleanly ({fit.message}; "
            f"at bounds: {fit.at_bounds}); raise max_nfev or n_starts"
        )
    vals = fit.as_dict()["parameters"]
    name = "synthetic-valve" if distribution == "lorentzian" else f"synthetic-valve-{distribution}"
    return replace(start, **{k: float(vals[k]["value"]) for k in names}, name=name), fit


def compare_models(
    *,
    quick: bool = False,
    seed: int = 0,
    actuator=None,
    preisach=None,
    n_starts: int | None = None,
    plot: str | None = None,
    record=None,
):
    """Fit RAM-FK, RAM-JA and RAM-GP to RAM-GP records and report the Table 2.5 metrics.

    ``quick`` uses a reduced protocol (amplitudes 2 and 9 V, 2 periods, 20 kHz, one start, fewer
    iterations) for tests; the full size is the Section 2.5.2 protocol.

    ``preisach`` is the true core of the records (a :class:`PreisachParameters` or a preset name;
    default :data:`~softlanding.model.preisach.VALVE_PREISACH`). With a Lorentzian truth the RAM-GP
    refit starts at 1.3 times the true values; with a core RAM-GP does not contain
    (``"synthetic-valve-gaussian"``) the refit is still RAM-GP's Lorentzian, started from
    :data:`~softlanding.model.preisach.VALVE_PREISACH`.
    """
    from ..identification.core import PARAMS, fit_core
    from ..identification.flux import estimate_flux
    from ..identification.synthetic import generate_core_record
    from ..model import preset
    from ..model.preisach import VALVE_PREISACH, preisach_preset

    valve = actuator or preset("thesis-table-2.2")
    pr = preisach_preset(preisach) if isinstance(preisach, str) else (preisach or preisach_preset())
    generated = record is None
    if generated:
        if quick:
            record = generate_core_record(
                valve, "gp", preisach=pr, amplitudes=(2.0, 9.0), periods=2, sampling_rate=20e3, seed=seed
            )
        else:
            record = generate_core_record(valve, "gp", preisach=pr, seed=seed)
    record.validate_for_identification()
    flux = estimate_flux(record, N=valve.N)
    starts = n_starts if n_starts is not None else (1 if quick else 3)
    nfev = 25 if quick else 60
    fits = {}
    for m in ("fk", "ja", "gp"):
        init = None
        if m == "gp" and pr.distribution == "lorentzian":
            # the refit starts away from the truth (all six parameters, α_mf included)
            init = {k: 1.3 * getattr(pr, k) for k in PARAMS["gp"]}
            init["alpha"] = init["alpha"] or 1e-5
        elif m == "gp":
            # the truth is not a RAM-GP: the refit starts from RAM-GP's valve core
            init = {k: getattr(VALVE_PREISACH, k) for k in PARAMS["gp"]}
        fits[m] = fit_core(
            record, valve, m, flux=flux, initial=init, n_starts=starts, seed=seed, max_nfev=nfev, strict=False
        )
    table = {
        m: {
            "wNRMSE_flux_percent": 100 * f.errors["wNRMSE_flux"],
            "wNRMSE_current_percent": 100 * f.errors["wNRMSE_current"],
            "thesis_percent": THESIS_TABLE_2_5[m],
            "converged": f.converged,
            "at_bounds": f.at_bounds,
        }
        for m, f in fits.items()
    }
    floor = fits["gp"].errors.get("noise_floor", {})
    out = {
        "table_2_5": table,
        "noise_floor_percent": {k: 100 * v for k, v in floor.items()},
        "ratios": {
            "ja_over_gp_flux": table["ja"]["wNRMSE_flux_percent"] / table["gp"]["wNRMSE_flux_percent"],
            "ja_over_gp_current": table["ja"]["wNRMSE_current_percent"] / table["gp"]["wNRMSE_current_percent"],
            "fk_over_gp_flux": table["fk"]["wNRMSE_flux_percent"] / table["gp"]["wNRMSE_flux_percent"],
            "fk_over_gp_current": table["fk"]["wNRMSE_current_percent"] / table["gp"]["wNRMSE_current_percent"],
            "fk_over_ja_flux": table["fk"]["wNRMSE_flux_percent"] / table["ja"]["wNRMSE_flux_percent"],
            "fk_over_ja_current": table["fk"]["wNRMSE_current_percent"] / table["ja"]["wNRMSE_current_percent"],
        },
        "fits": {m: f.as_dict() for m, f in fits.items()},
        "flux_estimate": flux.as_dict(),
        "truth": {"preisach": pr.as_dict()},
    }
    if plot:
        loops = {m: f.loop(record, valve, flux=flux) for m, f in fits.items()}
        plot_hysteresis_loops(
            fits,
            loops,
            plot,
            title=f"record made with the {pr.name} core ({pr.distribution} Preisach density)" if generated else None,
        )
        out["plot"] = str(plot)
    return out


def compare_models_over_records(
    seeds=(0, 1, 2, 3, 4), *, quick: bool = False, plot: str | None = None, progress=None, preisach=None
):
    """:func:`compare_models` on several records that differ only in their probe noise (``seeds``).

    RAM-GP's refit sits on the noise floor, set in flux by the flux estimate's error, while RAM-JA's
    error is mostly model mismatch, so the JA/GP ratios vary with the record. Returns the runs and,
    per ratio, the values per record, the median and the worst (largest for JA/GP, smallest for
    FK/GP). ``plot`` draws the loops of the first record; ``preisach`` is the records' true core
    (see :func:`compare_models`). A callable ``progress(done, total)`` is told the records fitted.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds: give at least one record seed")
    runs = []
    for k, s in enumerate(seeds):
        runs.append(compare_models(quick=quick, seed=s, plot=plot if k == 0 else None, preisach=preisach))
        if callable(progress):
            progress(k + 1, len(seeds))
    summary = {}
    for key in runs[0]["ratios"]:
        vals = [r["ratios"][key] for r in runs]
        summary[key] = {
            "per_record": vals,
            "median": statistics.median(vals),
            "worst": max(vals) if key.startswith("ja_") else min(vals),
        }
    return {"seeds": seeds, "runs": runs, "ratios": summary}
