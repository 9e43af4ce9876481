"""Chapter 2 studies: model comparison against the Preisach reference RAM-GP (Sections 2.5.2-2.5.3).

* :func:`compare_models` — records of the Section 2.5.2 protocol generated with RAM-GP
  (:data:`~softlanding.physics.preisach.VALVE_PREISACH`, probe noise), flux estimated from v and ι,
  then RAM-FK, RAM-JA and RAM-GP itself fitted to them (2.98)-(2.100): the Table 2.5 metrics
  (thesis: FK 9.536 % / 11.752 %, JA 2.055 % / 3.218 %, GP 2.671 % / 2.104 %) and the noise floor;
  the Fig. 2.9-style ι-φ loops of the fitted models.
* :func:`four_pulse_timing` — the Fig. 2.10 four-pulse simulation for the three models in one run,
  timed on the compiled kernels (thesis, MATLAB ode45: 14.37, 26.06, 209.37 ms).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

THESIS_TABLE_2_5 = {"fk": (9.536, 11.752), "ja": (2.055, 3.218), "gp": (2.671, 2.104)}
THESIS_TIMING_MS = {"fk": 14.37, "ja": 26.06, "gp": 209.37}


def four_pulse_signal():
    """6 V for 10 ms (does not move the armature), then three 24 V pulses of 10 ms (Fig. 2.10a)."""
    from ..sim import pulses

    return pulses([6.0, 24.0, 24.0, 24.0], [10e-3] * 4, base=0.0, gaps=[0.0, 10e-3, 15e-3, 15e-3],
                  quantity="voltage")


def four_pulse_timing(actuator=None, preisach=None, repeat: int = 50, rtol: float = 1e-8, t_end: float = 0.1):
    """Median wall time per four-pulse run for RAM-FK, RAM-JA and RAM-GP, calling the compiled
    integrators directly (as benchmarks/bench_simulate.py does for FK/JA), all in one run."""
    from ..actuators import preset
    from ..physics.preisach import preisach_preset
    from ..sim import kernel as K
    from ..sim import kernel_gp as KG
    from ..sim.gp import STACK_CAPACITY, pack_gp
    from ..sim.simulate import default_atol, model_code, pack_parameters

    valve = actuator or preset("thesis-table-2.2")
    pr = preisach or preisach_preset()
    sig = four_pulse_signal()
    atol = default_atol(valve, rtol)
    y0 = np.array([valve.z_max, 0.0, 0.0, 0.0])
    runs = {}
    for m in ("fk", "ja"):
        p = pack_parameters(valve, m)
        mc = model_code(m, False)
        runs[m] = lambda p=p, mc=mc: K.integrate(mc, K.INPUT_VOLTAGE, p, sig.times, sig.values, sig.interp_code, 0.0,
                                                 t_end, y0, K.MECH_UPPER, False, False, False, False, rtol, atol,
                                                 np.inf, 2_000_000, True, 4096)
    pg = pack_gp(valve)
    gpv = pr.pack(valve.l_c, valve.A_c)
    stack = np.zeros(STACK_CAPACITY)
    runs["gp"] = lambda: KG.integrate_gp(K.INPUT_VOLTAGE, pg, gpv, sig.times, sig.values, sig.interp_code, 0.0, t_end,
                                         y0, K.MECH_UPPER, False, False, False, False, rtol, atol, np.inf, 2_000_000,
                                         True, 4096, stack, 0, 1.0)
    out = {}
    for m, fn in runs.items():
        res = fn()  # compile / warm
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        out[m] = {"median_ms": 1e3 * statistics.median(ts), "thesis_matlab_ms": THESIS_TIMING_MS[m],
                  "contacts": int(res[6].shape[0]), "rhs_evaluations": int(res[10][2]),
                  "accepted_steps": int(res[10][0])}
    out["ratio_gp_over_ja"] = out["gp"]["median_ms"] / out["ja"]["median_ms"]
    out["ratio_ja_over_fk"] = out["ja"]["median_ms"] / out["fk"]["median_ms"]
    return out


def derive_valve_preisach(*, seed: int = 1, n_starts: int = 3, max_nfev: int = 60, start=None):
    """Fit RAM-GP (α_mf = 0) to a RAM-JA record of the full Section 2.5.2 protocol with Table 2.4b
    (``thesis-table-2.2``): how :data:`~softlanding.physics.preisach.VALVE_PREISACH` was obtained.

    Returns ``(PreisachParameters, CoreFit)``; ``start`` (a PreisachParameters) is the first start
    (default: the hand-chosen set M_s = 1.05e6 A/m, H_c = 180 A/m, σ = 120 A/m, M_rev = 2e5 A/m,
    H_rev = 1500 A/m used before the preset was derived).
    """
    from dataclasses import replace

    from ..actuators import preset
    from ..errors import SimulationError
    from ..identification.core import fit_core
    from ..identification.flux import estimate_flux
    from ..identification.synthetic import generate_core_record
    from ..physics.preisach import PreisachParameters

    valve = preset("thesis-table-2.2")
    if start is None:
        start = PreisachParameters(M_s=1.05e6, H_c=180.0, sigma=120.0, M_rev=2.0e5, H_rev=1500.0, alpha=0.0)
    names = ("M_s", "H_c", "sigma", "M_rev", "H_rev")
    record = generate_core_record(valve, "ja", seed=seed)
    flux = estimate_flux(record, N=valve.N)
    fit = fit_core(record, valve, "gp", flux=flux, initial={k: getattr(start, k) for k in names}, n_starts=n_starts,
                   seed=seed, max_nfev=max_nfev, strict=False, fixed={"alpha": 0.0})
    if not fit.converged or fit.at_bounds:
        raise SimulationError(f"RAM-GP fit to the RAM-JA record did not converge cleanly ({fit.message}; "
                              f"at bounds: {fit.at_bounds}); raise max_nfev or n_starts")
    vals = fit.as_dict()["parameters"]
    return replace(start, **{k: float(vals[k]["value"]) for k in names}, name="synthetic-valve"), fit


def compare_models(*, quick: bool = False, seed: int = 0, actuator=None, preisach=None, n_starts: int | None = None,
                   plot: str | None = None, record=None):
    """Fit RAM-FK, RAM-JA and RAM-GP to RAM-GP records and report the Table 2.5 metrics.

    ``quick`` uses a reduced protocol (amplitudes 2 and 9 V, 2 periods, 20 kHz, one start, fewer
    iterations) for tests; the full size is the Section 2.5.2 protocol.
    """
    from ..actuators import preset
    from ..identification.core import fit_core
    from ..identification.flux import estimate_flux
    from ..identification.synthetic import generate_core_record
    from ..physics.preisach import preisach_preset

    valve = actuator or preset("thesis-table-2.2")
    pr = preisach or preisach_preset()
    if record is None:
        if quick:
            record = generate_core_record(valve, "gp", preisach=pr, amplitudes=(2.0, 9.0), periods=2,
                                          sampling_rate=20e3, seed=seed)
        else:
            record = generate_core_record(valve, "gp", preisach=pr, seed=seed)
    record.validate()
    flux = estimate_flux(record, N=valve.N)
    starts = n_starts if n_starts is not None else (1 if quick else 3)
    nfev = 25 if quick else 60
    fits = {}
    for m in ("fk", "ja", "gp"):
        init = pr.as_dict() if m == "gp" else None
        if init:
            init = {k: init[k] for k in ("M_s", "H_c", "sigma", "M_rev", "H_rev")}
            # the refit starts away from the truth
            init = {k: v * 1.3 for k, v in init.items()}
        fits[m] = fit_core(record, valve, m, flux=flux, initial=init, n_starts=starts, seed=seed, max_nfev=nfev,
                           strict=False, fixed={"alpha": 0.0} if m == "gp" else None)
    table = {m: {"wNRMSE_flux_percent": 100 * f.errors["wNRMSE_flux"],
                 "wNRMSE_current_percent": 100 * f.errors["wNRMSE_current"],
                 "thesis_percent": THESIS_TABLE_2_5[m], "converged": f.converged, "at_bounds": f.at_bounds}
             for m, f in fits.items()}
    floor = fits["gp"].errors.get("noise_floor", {})
    out = {"table_2_5": table,
           "noise_floor_percent": {k: 100 * v for k, v in floor.items()},
           "ratios": {
               "ja_over_gp_flux": table["ja"]["wNRMSE_flux_percent"] / table["gp"]["wNRMSE_flux_percent"],
               "ja_over_gp_current": table["ja"]["wNRMSE_current_percent"] / table["gp"]["wNRMSE_current_percent"],
               "fk_over_gp_flux": table["fk"]["wNRMSE_flux_percent"] / table["gp"]["wNRMSE_flux_percent"],
               "fk_over_gp_current": table["fk"]["wNRMSE_current_percent"] / table["gp"]["wNRMSE_current_percent"]},
           "fits": {m: f.as_dict() for m, f in fits.items()},
           "flux_estimate": flux.as_dict(),
           "truth": {"preisach": pr.as_dict()}}
    if plot:
        plot_loops(record, flux, fits, valve, plot)
        out["plot"] = str(plot)
    return out


def plot_loops(record, flux, fits, actuator, path):
    """Fig. 2.9-style ι-φ curves: the record (flux estimate vs current) and each fitted model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..identification.core import CoreProblem

    fig, axes = plt.subplots(1, len(fits), figsize=(4.2 * len(fits), 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, (m, f) in zip(axes, fits.items()):
        prob = CoreProblem(record, actuator, m, flux=flux)
        vals = f.parameters or f.last_iterate
        phi, i = prob.simulate(vals)
        ax.plot(prob.i_exp, 1e6 * prob.phi_exp, ".", ms=1, color="0.6", label="record (estimated φ)")
        ax.plot(i, 1e6 * phi, "-", lw=0.8, label=f"RAM-{m.upper()} fit")
        ax.set_xlabel("ι [A]")
        ax.set_title(f"RAM-{m.upper()}: wNRMSE φ {100 * f.errors['wNRMSE_flux']:.2f} %, ι "
                     f"{100 * f.errors['wNRMSE_current']:.2f} %", fontsize=8)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("φ [µWb]")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
