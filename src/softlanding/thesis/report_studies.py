"""The studies that ``softlanding reproduce`` runs, one function per published table or figure group.

Each function receives a :class:`~softlanding.thesis.reproduce.StudyContext`, runs the study at the
context's size, and records published numbers (``ctx.compare``), figures (``ctx.figure``) and raw
results (``ctx.table``). Thesis values appear here only as the published side of a comparison;
they are never used to compute ours.
"""

from __future__ import annotations

import time

from ..plotting import (
    plot_closed_loop_states,
    plot_eos_pos,
    plot_estimation_sweep,
    plot_full_cycles,
    plot_gap_fit,
    plot_grouped_costs,
    plot_image,
    plot_model_responses,
    plot_normalized_costs,
    plot_open_loop_histograms,
    plot_phase_portraits,
    plot_reference_cycle,
    plot_reference_signals,
    plot_references_and_currents,
    plot_running_cost,
    plot_sampling_sweep,
    plot_sensitivities,
    plot_search_comparison,
    plot_sensorless_comparison,
    plot_sigma_z_sweep,
    plot_worst_case,
)
from .published import THESIS_C1
from .published import THESIS_REMOVAL_ORDER as THESIS_REMOVED
from .report import Study

# ------------------------------------------------------------------------------------ Chapter 2


def four_pulse(ctx):
    """Section 2.5.3 / Fig. 2.10: the four-pulse simulation (a weak first pulse that does not move
    the armature, then three that do) for RAM-FK, RAM-JA and RAM-GP, timed in one run against the
    thesis' MATLAB times."""
    from ..model import preset
    from ..sim import simulate
    from .chapter2 import four_pulse_signal, four_pulse_timing
    from .published import THESIS_TIMING_MS

    valve = preset("thesis-table-2.2")
    timing = four_pulse_timing(valve, repeat=ctx.pick(3, 20, 50), interpreted_repeat=ctx.pick(1, 3, 10))
    sig = four_pulse_signal()
    results, rows = {}, []
    for m in ("fk", "ja", "gp"):
        r = simulate(valve, sig, model=m, operation="making", t_end=100e-3, rtol=1e-8)
        results[m] = r
        first_moves = bool(r.contacts and r.contacts[0].time < 10e-3)
        rows.append({"model": m, **timing[m], "first_pulse_moves": first_moves})
        ctx.compare(
            f"four-pulse run time, RAM-{m.upper()}",
            THESIS_TIMING_MS[m],
            timing[m]["median_ms"],
            "ms",
            criterion="at_most",
            source="Section 2.5.3",
            note="thesis: MATLAB; ours: compiled kernel, rtol 1e-8, median",
        )
        ctx.compare(
            f"first (6 V) pulse moves the armature, RAM-{m.upper()}",
            "no",
            "yes" if first_moves else "no",
            criterion="equal",
            source="Section 2.5.3",
        )
    # Fig. 2.10: "the larger discrepancy corresponds to RAM-FK ...; RAM-JA and RAM-GP match fairly
    # well": rms differences between the models' trajectories on a common 10 µs grid, relative to the
    # range of the quantity
    import numpy as np

    grid = np.arange(0.0, 100e-3, 10e-6)
    traj = {
        m: {q: np.interp(grid, r.time, getattr(r, q)) for q in ("current", "flux", "position")}
        for m, r in results.items()
    }
    for q in ("current", "flux", "position"):
        span = max(float(np.ptp(traj[m][q])) for m in traj)
        d = {
            pair: float(np.sqrt(np.mean((traj[pair[0]][q] - traj[pair[1]][q]) ** 2)) / span)
            for pair in (("fk", "ja"), ("fk", "gp"), ("ja", "gp"))
        }
        ok = d[("ja", "gp")] < min(d[("fk", "ja")], d[("fk", "gp")])
        ctx.compare(
            f"four-pulse {q}: RAM-JA and RAM-GP closer to each other than either to RAM-FK",
            "yes",
            "yes" if ok else "no",
            criterion="equal",
            source="Fig. 2.10",
            note="rms difference / range: " + ", ".join(f"{a.upper()}-{b.upper()} {v:.3g}" for (a, b), v in d.items()),
        )
    quad = timing["gp_quadrature"]
    rows.append({"model": "gp_quadrature", **quad})
    ctx.compare(
        "four-pulse run time, RAM-GP with its density integrated each step",
        THESIS_TIMING_MS["gp"],
        quad["median_ms"],
        "ms",
        criterion="at_most",
        source="Section 2.5.3",
        note=f"the {quad['preisach']} core (coercive-interaction density, branch integrals by quadrature at "
        "every evaluation); compiled kernel, rtol 1e-8, median",
    )
    ctx.compare(
        "run time ratio RAM-GP / RAM-JA",
        THESIS_TIMING_MS["gp"] / THESIS_TIMING_MS["ja"],
        timing["ratio_gp_over_ja"],
        "",
        criterion="none",
        source="Section 2.5.3",
        note="RAM-GP's Lorentzian has closed-form branch integrals and explicit dynamics (no inversion), "
        "so it costs about as much as RAM-JA",
    )
    ctx.compare(
        "run time ratio RAM-GP / RAM-JA, density integrated each step",
        THESIS_TIMING_MS["gp"] / THESIS_TIMING_MS["ja"],
        timing["ratio_gp_quadrature_over_ja"],
        "",
        criterion="none",
        source="Section 2.5.3",
        note="the thesis: its GPM 'requires numerical integration in each time step' (Section 2.1)",
    )
    interp = timing.get("interpreted")
    if interp:
        for m in ("fk", "ja", "gp", "gp_quadrature"):
            label = "RAM-GP with its density integrated each step" if m == "gp_quadrature" else f"RAM-{m.upper()}"
            ctx.compare(
                f"four-pulse run time, {label}, scipy RK45 at ode45 tolerances",
                THESIS_TIMING_MS["gp" if m == "gp_quadrature" else m],
                interp[m]["median_ms"],
                "ms",
                criterion="none",
                source="Section 2.5.3",
                note="the thesis' setting: Dormand-Prince, rtol 1e-3, atol 1e-6, interpreted right-hand "
                "side (Python here, MATLAB there)",
            )
            rows.append({"model": f"{m} (scipy RK45, ode45 tolerances)", **interp[m]})
        ctx.compare(
            "run time ratio RAM-GP / RAM-JA, scipy RK45 at ode45 tolerances",
            THESIS_TIMING_MS["gp"] / THESIS_TIMING_MS["ja"],
            interp["ratio_gp_over_ja"],
            "",
            criterion="none",
            source="Section 2.5.3",
        )
    for label, t in (("compiled", timing), ("scipy RK45", interp)):
        if not t:
            continue
        for gp, form, note in (
            (
                "gp",
                "closed-form Lorentzian",
                "RAM-GP as issue 7 suggests (closed-form branch integrals, explicit dynamics, no inversion): that "
                "removes the per-step integration the thesis names as the GPM's cost",
            ),
            (
                "gp_quadrature",
                "density integrated each step",
                "the coercive-interaction density has no closed-form branch integrals: quadrature at every "
                "evaluation, the cost the thesis names (Section 2.1)",
            ),
        ):

            def name(m):
                return "RAM-GP" if m == gp else f"RAM-{m.upper()}"

            # Judged only for the RAM-GP the thesis timed: one whose branch integrals need quadrature at
            # every evaluation. The closed-form Lorentzian removes that cost by construction, so its ratio
            # and ordering are shown as information (they were judged before 0.3; see the CHANGELOG).
            judged = "equal" if gp == "gp_quadrature" else "none"
            why = (
                ""
                if gp == "gp_quadrature"
                else (
                    "; not judged: the thesis timed a RAM-GP that integrates its density at every step, which "
                    "the closed form does not"
                )
            )
            order = " < ".join(name(m) for m in sorted(("fk", "ja", gp), key=lambda m: t[m]["median_ms"]))
            ctx.compare(
                f"run-time ordering, {label}, RAM-GP {form}",
                "RAM-FK < RAM-JA < RAM-GP",
                order,
                criterion=judged,
                source="Section 2.5.3",
                note=why.lstrip("; "),
            )
            ctx.compare(
                f"RAM-GP at least 5x slower than RAM-JA, {label}, RAM-GP {form}",
                5.0,
                t[f"ratio_{gp}_over_ja"],
                "",
                criterion="at_least" if judged == "equal" else "none",
                source="issue 7",
                note=note + why,
            )
    ctx.table("four_pulse_timing", rows)
    fig = plot_model_responses(results, title="Four-pulse simulation (Table 2.2 valve)")
    moves_ok = all(not row["first_pulse_moves"] and row["contacts"] >= 3 for row in rows if "first_pulse_moves" in row)
    ctx.figure(
        fig,
        "four_pulse",
        "Fig. 2.10",
        "a 6 V pulse that leaves the armature at rest, then three 24 V pulses that each close and "
        "reopen the valve, for RAM-FK, RAM-JA and RAM-GP",
        moves_ok,
    )


def gap_fit(ctx):
    """Table 2.3 / (2.94)-(2.97): the gap reluctance fitted to an FEM-like table. The thesis' FEM
    data are not public; the table is generated from a richer geometry (unequal gaps with McLyman
    fringing and a side gap), see :mod:`softlanding.identification.synthetic`."""
    from ..identification.gap import fit_gap
    from ..identification.synthetic import generate_gap_table

    table = generate_gap_table()
    fit = fit_gap(table)
    nrmse_rg, nrmse_d = fit.nrmse_reluctance, fit.nrmse_derivative
    ctx.compare(
        "gap fit NRMSE of R_g",
        0.436,
        None if nrmse_rg is None else 100 * nrmse_rg,
        "%",
        criterion="none",
        source="Section 2.5.1",
        note="thesis: its FEM table; ours: generated multi-gap table (target < 1 %)",
    )
    ctx.compare(
        "gap fit NRMSE of R_g'",
        0.226,
        None if nrmse_d is None else 100 * nrmse_d,
        "%",
        criterion="none",
        source="Section 2.5.1",
        note="thesis: its FEM table; ours: generated multi-gap table (target < 1 %)",
    )
    ctx.compare(
        "gap fit NRMSE of R_g below 1 %",
        1.0,
        None if nrmse_rg is None else 100 * nrmse_rg,
        "%",
        criterion="at_most",
        source="issue 7",
    )
    ctx.compare(
        "gap fit NRMSE of R_g' below 1 %",
        1.0,
        None if nrmse_d is None else 100 * nrmse_d,
        "%",
        criterion="at_most",
        source="issue 7",
    )
    ctx.table(
        "gap_fit",
        [{"parameter": k, "value": v, "std": fit.std[k]} for k, v in fit.parameters.items()]
        + [{"parameter": "NRMSE_reluctance", "value": nrmse_rg}, {"parameter": "NRMSE_derivative", "value": nrmse_d}],
    )
    ctx.figure(
        plot_gap_fit(table, fit),
        "gap_fit",
        "Fig. 2.7",
        "gap reluctance and its derivative against position: markers the FEM data, lines the fitted "
        "(2.30), which follows both closely",
        nrmse_rg < 0.01 and nrmse_d < 0.01,
        note="our markers are the generated multi-gap table, not the thesis' FEM data",
    )


def model_comparison(ctx):
    """Table 2.5 and Fig. 2.9: RAM-FK, RAM-JA and a RAM-GP refit fitted to records generated with
    RAM-GP (the thesis fitted to measurements; ours are synthetic, see docs/ram-gp.md)."""
    from .chapter2 import compare_models_over_records
    from .published import THESIS_TABLE_2_5

    path_png = ctx.out_dir / "figures" / f"{ctx.key}_loops.png"
    over = compare_models_over_records(range(ctx.pick(1, 1, 5)), quick=ctx.size != "full", plot=str(path_png))
    res = over["runs"][0]
    rows = []
    for m, row in res["table_2_5"].items():
        rows.append({"model": m, **{k: v for k, v in row.items() if not isinstance(v, (list, tuple, dict))}})
        for j, what in enumerate(("flux", "current")):
            ctx.compare(
                f"Table 2.5 weighted NRMSE of {what}, RAM-{m.upper()}",
                THESIS_TABLE_2_5[m][j],
                row[f"wNRMSE_{what}_percent"],
                "%",
                criterion="none",
                source="Table 2.5",
                note="thesis: fit to measurements; ours: fit to synthetic RAM-GP records"
                + ("" if row["converged"] else "; this fit did not converge"),
            )
    r = res["ratios"]
    n_rec = len(over["seeds"])
    # Records of RAM-GP's own Lorentzian core contain the refit's family: its error sits on the noise
    # floor, so "RAM-JA within 1.5x of the refit" measures the floor, not the models. Shown, no longer
    # judged (0.3; the judged targets are on the cores below).
    for what in ("flux", "current"):
        ratio = over["ratios"][f"ja_over_gp_{what}"]
        floor = res["noise_floor_percent"][f"wNRMSE_{what}"]
        ctx.compare(
            f"RAM-JA / RAM-GP refit error ratio ({what}), records of RAM-GP's own Lorentzian core, median of {n_rec}",
            1.5,
            ratio["median"],
            "",
            criterion="none",
            source="Table 2.5 pattern",
            note=f"not judged: the records contain RAM-GP's own family, so the ratio measures the refit's "
            f"noise floor ({floor:.2f} % in the first record), not the models; per record "
            + ", ".join(f"{v:.2f}" for v in ratio["per_record"]),
        )
    ctx.table("table_2_5_ratios", [{"seed": s, **run["ratios"]} for s, run in zip(over["seeds"], over["runs"])])
    # The thesis' ratios came from a measured core that no model contains: judged on synthetic cores
    # that no fitted model contains either (RAM-GP's refit stays a Lorentzian), at the full protocol.
    n_other = ctx.pick(0, 1, 5)
    judged = "full" == ctx.size
    for core in ("gaussian", "coercive-interaction") if n_other else ():
        other = compare_models_over_records(
            range(n_other), quick=ctx.size != "full", preisach=f"synthetic-valve-{core}"
        )
        rt = other["ratios"]
        n = len(other["seeds"])
        size = f"worst of {n} records" if n > 1 else "one record"
        why = "" if judged else "; not judged: the reduced protocol (2 and 9 V, two periods, 20 kHz, few iterations)"
        for j, what in enumerate(("flux", "current")):
            fk_ja, fk_gp = rt[f"fk_over_ja_{what}"]["worst"], rt[f"fk_over_gp_{what}"]["worst"]
            ctx.compare(
                f"RAM-FK error at least 4x that of both hysteretic models ({what}), {core} core, {size}",
                4.0,
                min(fk_ja, fk_gp),
                "",
                criterion="at_least" if judged else "none",
                source="Table 2.5 (restated)",
                note=f"FK/JA {fk_ja:.2f}, FK/GP {fk_gp:.2f}" + why,
            )
            ja_gp = rt[f"ja_over_gp_{what}"]
            ctx.compare(
                f"RAM-JA error within 3x of RAM-GP's ({what}), {core} core, {size}",
                3.0,
                ja_gp["worst"],
                "",
                criterion="at_most" if judged else "none",
                source="Table 2.5 (restated)",
                note="per record " + ", ".join(f"{v:.2f}" for v in ja_gp["per_record"]) + why,
            )
            thesis_ratio = THESIS_TABLE_2_5["ja"][j] / THESIS_TABLE_2_5["gp"][j]
            ctx.compare(
                f"RAM-JA / RAM-GP error ratio ({what}), {core} core, median of {n}",
                round(thesis_ratio, 3),
                ja_gp["median"],
                "",
                criterion="none",
                source="Table 2.5 (measured core)",
                note="not judged: the thesis' measured core against a synthetic one; the ratio depends on "
                "how far the core is from each model family (docs/ram-gp.md)",
            )
        ctx.table(
            f"table_2_5_{core.replace('-', '_')}_core",
            [
                {
                    "seed": s,
                    **{
                        f"{m}_{what}_percent": row[f"wNRMSE_{what}_percent"]
                        for m, row in run["table_2_5"].items()
                        for what in ("flux", "current")
                    },
                    **run["ratios"],
                }
                for s, run in zip(other["seeds"], other["runs"])
            ],
        )
    ctx.compare(
        "RAM-FK error several times the RAM-GP refit (flux)",
        "yes",
        "yes" if r["fk_over_gp_flux"] >= 3 else "no",
        criterion="equal",
        source="Table 2.5 pattern",
        note=f"ratio {r['fk_over_gp_flux']:.2g}",
    )
    ctx.table("table_2_5", rows)
    from .report import FigureEntry

    svg = path_png.with_suffix(".svg")
    if path_png.exists():
        try:
            plot_image(path_png, svg)
        except Exception:  # noqa: BLE001 - the PNG is the figure; the SVG is a convenience copy
            svg = path_png
        ctx.figures.append(
            FigureEntry(
                "loops",
                "Fig. 2.9",
                "current-flux linkage loops of the measurements and the three fitted models: "
                "RAM-JA and RAM-GP follow the hysteresis, RAM-FK (no hysteresis) cannot",
                # what the figure shows (the 1.5x target is its own entry above)
                r["fk_over_gp_flux"] >= 3
                and res["table_2_5"]["fk"]["wNRMSE_flux_percent"] >= 3 * res["table_2_5"]["ja"]["wNRMSE_flux_percent"],
                f"{'reduced' if ctx.size != 'full' else 'full'} Section 2.5.2 protocol; loops of the first record",
                str(path_png.relative_to(ctx.out_dir)),
                str(svg.relative_to(ctx.out_dir)),
            )
        )


def identifiability_ranks(ctx):
    """Section 2.4.2: structural identifiability, reduced forms full rank, original forms not."""
    from ..identification.identifiability import identifiability

    cases = ctx.pick(
        (("fk", "reduced"),),
        (("fk", "reduced"), ("fk", "original")),
        (("fk", "reduced"), ("fk", "original"), ("ja", "reduced"), ("ja", "original")),
    )
    rows = []
    for model, form in cases:
        r = identifiability(model, form)
        rank, n, full = r.rank, len(r.parameters), r.full_rank
        rows.append({"model": model, "form": form, "rank": rank, "parameters": n})
        ctx.compare(
            f"RAM-{model.upper()} {form} parameterization identifiable (full rank)",
            "yes" if form == "reduced" else "no",
            "yes" if full else "no",
            criterion="equal",
            source="Section 2.4.2",
            note=f"rank {rank} of {n}",
        )
    ctx.table("identifiability", rows)


# ------------------------------------------------------------------------------------ Chapter 3


def table_3_3(ctx):
    """Table 3.3: E[|V_c|], E[|A_b|] and energy of EOS and POS, making and breaking."""
    from .chapter3 import TABLE_FIELDS
    from .published import THESIS_TABLE_3_3
    from .chapter3 import table_3_3 as compute

    t = compute()
    names = {
        "expected_contact_velocity": ("E[|V_c|]", "m/s"),
        "expected_bounced_acceleration": ("E[|A_b|]", "m/s²"),
        "energy": ("energy ∫u ι dt", "J"),
    }
    rows = []
    for row in t["rows"]:
        op, m = row["operation"], row["method"]
        for f, ref in zip(TABLE_FIELDS, THESIS_TABLE_3_3[op][m]):
            label, unit = names[f]
            ctx.compare(
                f"{op} {m.upper()} {label}",
                ref,
                row[f],
                unit,
                0.10,
                source="Table 3.3",
                note="weights (1e6, 1, 1) in SI (docs/thesis-corrections.md#c-t3-2-weights)"
                + ("" if row["converged"] else "; NOT converged"),
            )
        rows.append({k: v for k, v in row.items() if not isinstance(v, dict)})
        ctx.compare(
            f"{op} {m.upper()} solve time",
            10.0,
            row["solve_time"],
            "s",
            criterion="at_most",
            source="issue 3",
            note="solve_bvp with continuation, in this process (a fresh process adds "
            "≈ 1-2 s of imports and compilation)",
        )
    for op, o in t["ordering"].items():
        ok = o["pos_lower_contact_velocity"] and o["pos_lower_bounced_acceleration"] and o["pos_higher_energy"]
        ctx.compare(
            f"{op}: POS below EOS in both expectations at a higher energy",
            "yes",
            "yes" if ok else "no",
            criterion="equal",
            source="Table 3.3",
        )
    ctx.table("table_3_3", rows)
    from .chapter3 import chapter3_actuator, full_cycle_signals, optimal_trajectory

    act = chapter3_actuator()
    trajs = {op: {m: optimal_trajectory(act, op, m) for m in ("eos", "pos")} for op in ("making", "breaking")}
    # Section 3.5.1: "both voltage signals saturate to u_lb = -45 V and u_ub = 45 V", read as the POS
    # signals of Figs. 3.3a-b (making and breaking; the paragraph contrasts POS with EOS); EOS shown
    reach = 1e-3  # a bound counts as reached within 0.1 % of it
    for op in ("making", "breaking"):
        for m in ("pos", "eos"):
            tr = trajs[op][m]
            both = bool(tr.u.max() >= act.u_max * (1 - reach) and tr.u.min() <= act.u_min * (1 - reach))
            ctx.compare(
                f"{op} {m.upper()}: the optimal voltage reaches both bounds ±{act.u_max:g} V",
                "yes",
                "yes" if both else "no",
                criterion="equal" if m == "pos" else "none",
                source="Section 3.5.1, Fig. 3.3",
                note=f"range {tr.u.min():.2f} .. {tr.u.max():.2f} V; "
                + (
                    "the thesis' sentence read as the POS signals"
                    if m == "pos"
                    else "not judged: the sentence is read as the POS signals"
                ),
            )
            # "a noticeable discrepancy [of h# from the current], but small enough to justify the
            # approximation": read as at most 10 % of the peak current
            gap = float(abs(tr.h_aux - tr.i).max() / abs(tr.i).max())
            ctx.compare(
                f"{op} {m.upper()}: auxiliary output h# (3.43) within 10 % of the peak current (3.44)",
                0.10,
                gap,
                "",
                criterion="at_most",
                source="Section 3.5.1, Figs. 3.3c-d",
                note="max |h# - ι| / max |ι|; the thesis: 'a noticeable discrepancy, but small enough'; "
                "10 % is our reading of 'small'",
            )
    ctx.figure(
        plot_eos_pos(trajs),
        "eos_pos",
        "Fig. 3.3",
        "simulated EOS and POS operations: POS brakes earlier and harder and approaches the stop slowly "
        "over a wider band of positions, at a higher energy",
        None,
    )
    cycles = {m: full_cycle_signals(act, m) for m in ("eos", "pos")}
    ctx.figure(
        plot_full_cycles(cycles),
        "full_cycles",
        "Fig. 3.6",
        "open-loop soft-landing voltage (and current) signals for complete making and breaking cycles: "
        "steady values, the optimized interval and feasible transitions",
        None,
    )


def sigma_z_and_portraits(ctx):
    """Fig. 3.5 (σ_z sweep) and Fig. 3.4 (phase portraits near the expected contact position)."""
    from .chapter3 import phase_portraits, sigma_z_sweep

    sigmas = ctx.pick(
        (2e-5, 1e-4), (1e-8, 1e-7, 1e-6, 1e-5, 2e-5, 1e-4), (1e-8, 3e-8, 1e-7, 3e-7, 1e-6, 3e-6, 1e-5, 2e-5, 5e-5, 1e-4)
    )
    sw = sigma_z_sweep(sigmas=sigmas)
    rows, better = [], True
    for op in ("making", "breaking"):
        for k, sz in enumerate(sw["sigma_z"]):
            row = {"operation": op, "sigma_z": sz}
            for m in ("eos", "pos"):
                for f in ("expected_contact_velocity", "expected_bounced_acceleration", "converged"):
                    row[f"{m}_{f}"] = sw[op][m][f][k]
            rows.append(row)
            better = (
                better
                and row["pos_expected_contact_velocity"] < row["eos_expected_contact_velocity"]
                and row["pos_expected_bounced_acceleration"] < row["eos_expected_bounced_acceleration"]
            )
    ctx.table("sigma_z_sweep", rows)
    ctx.compare(
        "POS below EOS in E[|V_c|] and E[|A_b|] for every σ_z",
        "yes",
        "yes" if better else "no",
        criterion="equal",
        source="Fig. 3.5",
    )
    fig = plot_sigma_z_sweep(sw)
    ctx.figure(
        fig,
        "sigma_z_sweep",
        "Fig. 3.5",
        "E[|V_c|] and E[|A_b|] of EOS and POS against σ_z: POS below EOS everywhere; as σ_z → 0 the "
        "velocities vanish while the EOS bounced acceleration stays substantial",
        better,
    )
    pp = phase_portraits()
    fig = plot_phase_portraits(pp)
    ctx.figure(
        fig,
        "phase_portraits",
        "Fig. 3.4",
        "v(z) and a_b,sat(z) near μ_z with the contact-position density: EOS reaches v = 0 and a_b,sat = 0 "
        "exactly at μ_z, POS keeps a small steady velocity across the density",
        None,
    )


def open_loop_monte_carlo(ctx):
    """Figs. 3.7-3.8: perturbed making and breaking commutations under POS and EOS full-cycle
    signals, voltage vs current input, σ_T = 0, 5, 10 K; equivalent contact velocity (3.68)."""
    from .chapter3 import grid_findings, open_loop_study

    n_runs = ctx.pick(100, 5000, 50_000)
    judged = "none" if ctx.size == "smoke" else "equal"  # 300 valves cannot separate σ_T = 10 K cases
    cases = (("voltage", 0.0), ("voltage", 5.0), ("voltage", 10.0), ("current", 0.0), ("current", 10.0))
    out, rows = [], []
    t0 = time.perf_counter()
    for m in ("eos", "pos"):
        for inp, sT in cases:
            st = open_loop_study(
                m,
                inp,
                sT,
                n_runs,
                0,
                workers=ctx.workers,
                scheduler=ctx.scheduler,
                progress=False,
                store=ctx.out_dir / "cache" / f"openloop_{m}_{inp}_T{sT:g}_{n_runs}.sqlite",
            )
            out.append(st)
            for op in ("making", "breaking"):
                sm = st["summary"][op]
                rows.append(
                    {
                        "method": m,
                        "input": inp,
                        "sigma_T": sT,
                        "operation": op,
                        "runs": n_runs,
                        **{k: v for k, v in sm.items() if not isinstance(v, (list, dict))},
                    }
                )
    wall = time.perf_counter() - t0
    ctx.table("open_loop", rows)
    f = grid_findings(out)
    pos_better = all(all(v.values()) for v in f["pos_better"].values())
    cur_same = all(all(v.values()) for v in f["current_unaffected"].values())
    volt_worse = all(all(v.values()) for v in f["voltage_worsens"].values())
    ctx.compare(
        "POS better than EOS for every input and σ_T (mean v_c,eq)",
        "yes",
        "yes" if pos_better else "no",
        criterion=judged,
        source="Section 3.5.2",
    )
    ctx.compare(
        "current input unaffected by σ_T", "yes", "yes" if cur_same else "no", criterion=judged, source="Section 3.5.2"
    )
    ctx.compare(
        "voltage input worsens as σ_T grows",
        "yes",
        "yes" if volt_worse else "no",
        criterion="equal",
        source="Section 3.5.2",
    )
    fewer = all(all(v.values()) for v in f["pos_fewer_bounces"].values())
    ctx.compare(
        "POS has a smaller fraction of bounced commutations than EOS in every case",
        "yes",
        "yes" if fewer else "no",
        criterion=judged,
        source="Section 3.5.2, Figs. 3.7-3.8",
        note="; ".join(
            f"{k}: " + ", ".join(f"{op} {'yes' if ok else 'no'}" for op, ok in v.items())
            for k, v in f["pos_fewer_bounces"].items()
        ),
    )
    worse, detail = True, []
    for c in out:
        for op in ("making", "breaking"):
            sm = c["summary"][op]
            if 0 < sm["bounce_fraction"] < 1:  # both kinds present
                worse = worse and sm["mean_bounce"] > sm["mean_no_bounce"]
                detail.append(
                    f"{c['settings']['method']} {c['settings']['input']} {c['settings']['sigma_temperature']:g} "
                    f"{op} {sm['mean_bounce']:.3f}/{sm['mean_no_bounce']:.3f}"
                )
    ctx.compare(
        "bounced commutations worse on average than those without (every case with both)",
        "yes",
        "yes" if worse else "no",
        criterion=judged,
        source="Section 3.5.2",
        note="mean v_c,eq with / without bounces [m/s]: " + "; ".join(detail),
    )
    by = {
        (c["settings"]["method"], c["settings"]["input"], c["settings"]["sigma_temperature"]): c["summary"] for c in out
    }
    for m in ("eos", "pos"):
        cur = by[(m, "current", 0.0)]
        for op in ("making", "breaking"):
            volt = {sT: sm[op]["mean"] for (mm, inp, sT), sm in by.items() if mm == m and inp == "voltage"}
            from5 = all(v > cur[op]["mean"] for sT, v in volt.items() if sT >= 5.0)
            ctx.compare(
                f"{m.upper()} {op}: current input better than voltage input for σ_T ≥ 5 °C",
                "yes",
                "yes" if from5 else "no",
                criterion=judged,
                source="Section 3.5.2",
                note=f"mean v_c,eq current {cur[op]['mean']:.4f} m/s; voltage "
                + ", ".join(f"σ_T = {sT:g}: {v:.4f}" for sT, v in sorted(volt.items()))
                + ("" if op == "making" else "; breaking: 'the conclusions ... are analogous'"),
            )
        ctx.compare(
            f"{m.upper()} making: voltage input without temperature change the best case",
            "yes",
            "yes" if by[(m, "voltage", 0.0)]["making"]["mean"] < cur["making"]["mean"] else "no",
            criterion=judged,
            source="Section 3.5.2, Fig. 3.7",
            note=f"mean v_c,eq voltage σ_T = 0: {by[(m, 'voltage', 0.0)]['making']['mean']:.4f} m/s, "
            f"current: {cur['making']['mean']:.4f} m/s",
        )
    ctx.compare(
        "commutations per second (making + breaking)",
        None,
        2 * len(out) * n_runs / wall,
        "1/s",
        criterion="none",
        note=f"{len(out)} cases × {n_runs} valves in {wall:.1f} s",
    )
    holds = (pos_better and cur_same and volt_worse) if judged == "equal" else None
    shown = [c for c in out if (c["settings"]["input"], c["settings"]["sigma_temperature"]) in cases[:4]]
    for op, figname in (("making", "Fig. 3.7"), ("breaking", "Fig. 3.8")):
        ctx.figure_written_by(
            lambda path, op=op: plot_open_loop_histograms(shown, op, path),
            f"histograms_{op}",
            figname,
            f"histograms of the equivalent contact velocity of {op} commutations, EOS vs "
            "POS, voltage (σ_T = 0, 5, 10 °C) and current input, split by bounce / no bounce: POS "
            "better everywhere, current input immune to temperature, voltage input worse as σ_T grows",
            holds,
            note=f"{n_runs} perturbed valves per case",
        )


# ------------------------------------------------------------------------------------ Chapter 4


def r2r_input(ctx):
    """Section 4.5.1, Fig. 4.1: POS reference trajectories and the nominal current of the input
    function (4.57)-(4.59), with the flatness condition (4.47) checked."""
    from .chapter4 import nominal_parametrization

    params = {op: nominal_parametrization(op) for op in ("making", "breaking")}
    ok = True
    for op, p in params.items():
        _, cur, rep = p.motion_current([0.0] * p.dim, warn=False)
        ok = ok and rep.feasible
        ctx.compare(
            f"{op}: flatness condition (4.47) holds over the nominal motion",
            "yes",
            "yes" if rep.feasible else "no",
            criterion="equal",
            source="Section 4.4.1",
            note=f"nominal current {min(cur):.3f} … {max(cur):.3f} A",
        )
    ctx.figure(
        plot_references_and_currents(params),
        "references_currents",
        "Fig. 4.1",
        "desired position trajectories (POS, Table 3.2 settings) and the nominal current signals of "
        "making and breaking",
        ok,
        note="POS weights of the run-to-run setting (1e6, 1, 30)",
    )


def _r2r_summary(ctx, store: str, search: str, group: int | None = None, **study_kw) -> dict:
    """One run-to-run Monte Carlo study on the context's executor, stored under cache/``store``;
    returns :func:`~softlanding.thesis.chapter4.summarize` of it (with ``group``, also the costs
    pooled in blocks of ``group`` commutations under ``"groups"``)."""
    from .chapter4 import r2r_study, summarize, summarize_groups

    res = r2r_study(
        search,
        seed=0,
        workers=ctx.workers,
        scheduler=ctx.scheduler,
        progress=False,
        local="inline" if ctx.size == "smoke" else "processes",
        store=ctx.out_dir / "cache" / f"{store}.sqlite",
        **study_kw,
    )
    out = summarize(res)
    if group:
        out["groups"] = summarize_groups(res, group)
    return out


def _final_rows(summary: dict, **labels) -> list[dict]:
    """Rows of the final running average cost (mean, p25, p75 at the last commutation) per operation."""
    return [
        {
            **labels,
            "operation": op,
            "mean_final": summary[op]["mean"][-1],
            "p25_final": summary[op]["p25"][-1],
            "p75_final": summary[op]["p75"][-1],
        }
        for op in ("making", "breaking")
    ]


def r2r_comparison(ctx):
    """Fig. 4.2: running average cost (4.76) of R2R-BO, R2R-NM, R2R-PS and an off-the-shelf
    optimizer over the commutations, for two parameter spreads σ_p."""
    from .chapter4 import current_setup

    runs = ctx.pick(1, 20, 500)
    commutations = ctx.pick(6, 200, 200)
    judged = "none" if ctx.size == "smoke" else "equal"  # a smoke run is too short to rank searches
    sigmas = ctx.pick((1e-3,), (1e-3, 1e-2), (1e-3, 2e-3, 5e-3, 1e-2))
    searches = ("bo", "nm", "ps", "baseline")
    setup = current_setup()
    rows, summaries = [], {}
    for sigma_p in sigmas:
        summaries[sigma_p] = {}
        for search in searches:
            s = _r2r_summary(
                ctx,
                f"r2r_{search}_{sigma_p:g}_{runs}x{commutations}",
                search,
                runs=runs,
                commutations=commutations,
                sigma_p=sigma_p,
                setup=setup,
            )
            summaries[sigma_p][search] = s
            rows += _final_rows(s, sigma_p=sigma_p, search=search, runs=runs, commutations=commutations)
    ctx.table("running_cost_final", rows)
    holds_all = True
    for sigma_p in sigmas:
        for op in ("making", "breaking"):
            m = {k: summaries[sigma_p][k][op]["mean"][-1] for k in searches}
            order = m["bo"] < m["nm"] < m["ps"]
            ctx.compare(
                f"σ_p = {sigma_p:g}, {op}: R2R-BO < R2R-NM < R2R-PS at j = {commutations}",
                "yes",
                "yes" if order else "no",
                criterion=judged,
                source="Fig. 4.2",
                note=f"mean running cost BO {m['bo']:.3g}, NM {m['nm']:.3g}, PS {m['ps']:.3g} m²/s²",
            )
            ctx.compare(
                f"σ_p = {sigma_p:g}, {op}: R2R-BO below the off-the-shelf optimizer",
                "yes",
                "yes" if m["bo"] < m["baseline"] else "no",
                criterion=judged,
                source="issue 4",
                note=f"optuna TPE {m['baseline']:.3g} m²/s²",
            )
            holds_all = holds_all and order and m["bo"] < m["baseline"]
        ctx.figure_written_by(
            lambda path, s=summaries[sigma_p], sp=sigma_p: plot_running_cost(s, path, f"σ_p = {sp:g}"),
            f"running_cost_sigma_{sigma_p:g}",
            "Fig. 4.2",
            "mean and 25-75 % band of the running average cost over 200 commutations: R2R-BO "
            "learns fastest, then R2R-NM, then R2R-PS, in making and breaking",
            holds_all if judged == "equal" else None,
            note=f"{runs} runs × {commutations} commutations, σ_p = {sigma_p:g}",
        )
    # The other reading of the POS weights: Chapter 3's (1e6, 1, 1), which reproduces Table 3.3 (the
    # run-to-run setting uses (1e6, 1, 30), with which Algorithm 4.4 removes the Appendix C.1
    # variables). Shown, not judged, so that a reader sees whether BO < NM < PS depends on it.
    if ctx.size != "smoke":
        from ..design.optimal import DEFAULT_WEIGHTS

        setup3 = current_setup(weights=DEFAULT_WEIGHTS)
        dims = {op: len(setup3["operations"][op]["active"]) for op in ("making", "breaking")}
        wtxt = ", ".join(f"{x:g}" for x in DEFAULT_WEIGHTS)
        rows3 = []
        for sigma_p in (1e-3, 1e-2):
            s3 = {
                k: _r2r_summary(
                    ctx,
                    f"r2r_w1_{k}_{sigma_p:g}_{runs}x{commutations}",
                    k,
                    runs=runs,
                    commutations=commutations,
                    sigma_p=sigma_p,
                    setup=setup3,
                )
                for k in ("bo", "nm", "ps")
            }
            for op in ("making", "breaking"):
                m3 = {k: s3[k][op]["mean"][-1] for k in s3}
                ctx.compare(
                    f"σ_p = {sigma_p:g}, {op}: R2R-BO < R2R-NM < R2R-PS at j = {commutations}, Chapter 3's POS weights",
                    "yes",
                    "yes" if m3["bo"] < m3["nm"] < m3["ps"] else "no",
                    criterion="none",
                    source="Fig. 4.2 (both readings)",
                    note=f"weights ({wtxt}), d = {dims[op]} after Algorithm 4.4; mean running cost BO "
                    f"{m3['bo']:.3g}, NM {m3['nm']:.3g}, PS {m3['ps']:.3g} m²/s²",
                )
            for k in s3:
                rows3 += _final_rows(
                    s3[k], sigma_p=sigma_p, search=k, runs=runs, commutations=commutations, reference_weights=wtxt
                )
            ctx.figure_written_by(
                lambda path, s=s3, sp=sigma_p: plot_running_cost(s, path, f"σ_p = {sp:g}, weights ({wtxt})"),
                f"running_cost_chapter3_weights_sigma_{sigma_p:g}",
                "Fig. 4.2 (both readings)",
                "the same comparison on reference trajectories with Chapter 3's POS weights",
                None,
                note=f"{runs} runs × {commutations} commutations; d = {dims['making']} making, "
                f"{dims['breaking']} breaking",
            )
        ctx.table("running_cost_final_chapter3_weights", rows3)
    # the paragraph's other conclusions, at j = J (mean running cost (4.76))
    final = {
        sp: {k: {op: summaries[sp][k][op]["mean"][-1] for op in ("making", "breaking")} for k in searches}
        for sp in sigmas
    }
    fmt = lambda v: f"{v:.3g}"  # noqa: E731
    if len(sigmas) > 1:
        for op in ("making", "breaking"):
            worse = all(final[a][k][op] < final[b][k][op] for k in searches for a, b in zip(sigmas, sigmas[1:]))
            ctx.compare(
                f"{op}: every search's cost grows with σ_p",
                "yes",
                "yes" if worse else "no",
                criterion=judged,
                source="Section 4.5.3",
                note="; ".join(f"{k}: " + " < ".join(fmt(final[sp][k][op]) for sp in sigmas) for k in searches),
            )
            gap = [final[sp]["nm"][op] - final[sp]["bo"][op] for sp in sigmas]
            rel = [g / final[sp]["nm"][op] for g, sp in zip(gap, sigmas)]
            ctx.compare(
                f"{op}: the gap R2R-NM − R2R-BO grows with σ_p",
                "yes",
                "yes" if all(a < b for a, b in zip(gap, gap[1:])) else "no",
                criterion=judged,
                source="Section 4.5.3",
                note="NM − BO at σ_p = "
                + ", ".join(f"{sp:g}: {fmt(g)} m²/s² ({100 * r:.0f} % of NM)" for sp, g, r in zip(sigmas, gap, rel)),
            )
    for sp in sigmas:
        lower = all(final[sp][k]["breaking"] < final[sp][k]["making"] for k in searches)
        ctx.compare(
            f"σ_p = {sp:g}: breaking costs below making for every search",
            "yes",
            "yes" if lower else "no",
            criterion=judged,
            source="Section 4.5.3",
            note="; ".join(f"{k} {fmt(final[sp][k]['breaking'])} vs {fmt(final[sp][k]['making'])}" for k in searches),
        )
        gain = {op: (final[sp]["nm"][op] - final[sp]["bo"][op]) / final[sp]["nm"][op] for op in ("making", "breaking")}
        ctx.compare(
            f"σ_p = {sp:g}: R2R-BO's improvement over R2R-NM smaller in breaking than in making",
            "yes",
            "yes" if gain["breaking"] < gain["making"] else "no",
            criterion=judged,
            source="Section 4.5.3",
            note=f"(NM − BO) / NM: making {100 * gain['making']:.0f} %, breaking {100 * gain['breaking']:.0f} %",
        )


def r2r_experiment(ctx):
    """Section 4.5.4 (Fig. 4.3), simulated counterpart: five perturbed valves, ten R2R sessions each,
    making costs normalized by the valve's uncontrolled (0 → 60 V square pulse) cost."""
    from .chapter4 import current_setup, experiment_study, improvements
    from .published import THESIS_EXPERIMENT_IMPROVEMENT

    units, sessions = ctx.pick(1, 5, 5), ctx.pick(1, 2, 10)
    commutations = ctx.pick(6, 200, 200)
    firsts = ctx.pick((6,), (25, 50, 100, 200), (25, 50, 100, 200))
    judged = "none" if ctx.size == "smoke" else "equal"
    imps, rows = {}, []
    setup = current_setup()
    for search in ("ps", "nm", "bo"):
        res = experiment_study(
            search,
            units=units,
            sessions=sessions,
            commutations=commutations,
            seed=0,
            setup=setup,
            workers=ctx.workers,
            scheduler=ctx.scheduler,
            progress=False,
            local="inline" if ctx.size == "smoke" else "processes",
            store=ctx.out_dir / "cache" / f"r2rexp_{search}_{units}x{sessions}x{commutations}.sqlite",
        )
        imps[search] = improvements(res, firsts)
        for N, v in imps[search].items():
            rows.append(
                {
                    "search": search,
                    "first_commutations": N,
                    "units": units,
                    "sessions": sessions,
                    "improvement": v["improvement"],
                    "median_normalized_cost": v["median_normalized"],
                }
            )
            thesis = THESIS_EXPERIMENT_IMPROVEMENT.get(N, {}).get(search)
            if thesis is not None:
                ctx.compare(
                    f"making, first {N} commutations: average improvement of R2R-{search.upper()} over uncontrolled",
                    100 * thesis,
                    100 * v["improvement"],
                    "%",
                    criterion="none",
                    source="Section 4.5.4",
                    note="measured on five real valves (audio cost (4.77)) against simulated valves "
                    "(Σ v_c²): a counterpart, not judged",
                )
    ctx.table("improvements", rows)
    holds = True
    for N in firsts:
        if N in THESIS_EXPERIMENT_IMPROVEMENT or ctx.size == "smoke":
            imp = {k: imps[k][N]["improvement"] for k in imps}
            order = imp["ps"] < imp["nm"] < imp["bo"]
            holds = holds and order
            ctx.compare(
                f"first {N} commutations: improvement R2R-PS < R2R-NM < R2R-BO",
                "yes",
                "yes" if order else "no",
                criterion=judged,
                source="Section 4.5.4",
                note=", ".join(f"{k.upper()} {100 * x:.0f} %" for k, x in imp.items()),
            )
    ctx.figure_written_by(
        lambda path: plot_normalized_costs(imps, path, "simulated counterpart of Fig. 4.3"),
        "normalized_costs",
        "Fig. 4.3",
        "histograms of normalized making costs for the first 25, 50, 100 and 200 commutations: "
        "every R2R improves on the uncontrolled valve, R2R-BO most and R2R-PS least",
        holds if judged == "equal" else None,
        note=f"{units} simulated valves × {sessions} sessions × {commutations} commutations",
    )


# ------------------------------------------------------------------------------------ Appendix B


def voltage_r2r(ctx):
    """Appendix B, Figs. B.3-B.4: run-to-run voltage control with two-interval bang-bang profiles
    (B.1) on the Table B.1 valve, R2R-BO against R2R-NM and R2R-PS for several σ_z."""
    runs = ctx.pick(1, 10, 500)
    commutations = ctx.pick(6, 200, 200)
    sigmas = ctx.pick((1e-6,), (1e-6, 2e-5), (1e-6, 1e-5, 2e-5, 5e-5))
    judged = "none" if ctx.size == "smoke" else "equal"
    rows, holds = [], True
    for sigma_z in sigmas:
        summaries = {}
        for search in ("bo", "nm", "ps"):
            summaries[search] = _r2r_summary(
                ctx,
                f"r2rv_{search}_{sigma_z:g}_{runs}x{commutations}",
                search,
                group=5,
                input="voltage",
                runs=runs,
                commutations=commutations,
                sigma_z=sigma_z,
            )
            rows += _final_rows(summaries[search], sigma_z=sigma_z, search=search, runs=runs, commutations=commutations)
        for op in ("making", "breaking"):
            m = {k: summaries[k][op]["mean"][-1] for k in summaries}
            best = m["bo"] < min(m["nm"], m["ps"])
            holds = holds and best
            ctx.compare(
                f"σ_z = {sigma_z:g}, {op}: R2R-BO lowest running cost at j = {commutations}",
                "yes",
                "yes" if best else "no",
                criterion=judged,
                source="Appendix B.3",
                note=f"BO {m['bo']:.3g}, NM {m['nm']:.3g}, PS {m['ps']:.3g} m²/s²",
            )
        ctx.figure_written_by(
            lambda path, s=summaries, sz=sigma_z: plot_running_cost(s, path, f"voltage, σ_z = {sz:g} m"),
            f"running_cost_sigma_z_{sigma_z:g}",
            "Figs. B.3-B.4",
            "running average cost of voltage run-to-run with bang-bang profiles: R2R-BO learns "
            "fastest at every σ_z, costs grow with σ_z",
            holds if judged == "equal" else None,
            note=f"{runs} runs × {commutations} commutations; BO settings for voltage are ours",
        )
        if sigma_z == sigmas[0]:
            # Fig. B.3 as the thesis draws it: the costs themselves, pooled 5 commutations at a time
            groups = {k: v["groups"] for k, v in summaries.items()}
            ctx.table(
                f"grouped_costs_sigma_z_{sigma_z:g}",
                [
                    {"search": k, "operation": op, "last_commutation": j, "mean": m, "p25": a, "p75": b}
                    for k, g in groups.items()
                    for op in ("making", "breaking")
                    for j, m, a, b in zip(g[op]["last"], g[op]["mean"], g[op]["p25"], g[op]["p75"])
                ],
            )
            ctx.figure_written_by(
                lambda path, g=groups, sz=sigma_z: plot_grouped_costs(g, path, f"voltage, σ_z = {sz:g} m", 5),
                f"grouped_costs_sigma_z_{sigma_z:g}",
                "Fig. B.3",
                "the costs ψ pooled 5 commutations at a time (R2R-PS spends 5 per iteration): R2R-PS reaches "
                "costs close to zero in its 25th percentile but converges slowly in mean; R2R-NM and R2R-BO "
                "converge faster, R2R-BO fastest",
                None,
                note=f"{runs} runs × 5 commutations per point; the running averages are the figure above",
            )
    ctx.table("running_cost_final", rows)


# ------------------------------------------------------------------------------------ Appendix C


def dimension_reduction(ctx):
    """Appendix C.1: Algorithm 4.4 on the Section 4.5.1 setting (χ_tol = 1 mA), the replacement
    vectors against (C.1)-(C.6), the removed variables against the thesis' R_c0, k_eddy, k_sp#, and
    the observability analysis (4.52)-(4.53) beside it."""
    import numpy as np

    from ..control.reduction import observability, reduce_dimension, sensitivity_history
    from ..design.optimal import DEFAULT_WEIGHTS
    from .chapter4 import R2R_REFERENCE_WEIGHTS, nominal_parametrization
    from .published import THESIS_REDUCED_DIM, THESIS_REPLACEMENT_VECTORS

    rows = []
    histories = {"tolerance": 1e-3}
    first_three_ok = []
    w = ", ".join(f"{x:g}" for x in R2R_REFERENCE_WEIGHTS)
    for op in ("making", "breaking"):
        par = nominal_parametrization(op)
        r = reduce_dimension(par, 1e-3)
        histories[op] = sensitivity_history(par, r)
        first_three_ok.append(
            r.removed[:3] == list(THESIS_REMOVED) and all(st.max_error <= 1e-3 * (1 + 1e-6) for st in r.steps[:3])
        )
        first = r.steps[0]
        chi = [round(1e3 * c) for c in first.chi]
        ref = THESIS_C1[op]
        dev = max(abs(c - t) for c, t in zip(chi[:6], ref[:6])) * 1e-3
        ctx.compare(f"{op}: first variable removed", "R_c0", first.removed, criterion="equal", source="Appendix C.1")
        ctx.compare(
            f"{op}: first replacement vector χ_\\7, largest deviation of the entries y0 … N#",
            0.0,
            dev,
            "(χ units)",
            criterion="none",
            source="(C.1)-(C.2)",
            note=f"ours {chi} ×1e-3, thesis {list(ref)} ×1e-3; the φ_sat# entry has the thesis' magnitude "
            "and the opposite sign, as in every printed vector (a sign convention)",
        )
        # (C.1)-(C.6): every printed vector against ours, as the relative Euclidean distance after the
        # φ_sat# sign convention. The first pass (C.1)-(C.2) sits at 0.08-0.11 (measured); the later
        # vectors are judged at 0.25, about twice that.
        for k, (st, printed) in enumerate(zip(r.steps, THESIS_REPLACEMENT_VECTORS[op])):
            eq = ("(C.1)", "(C.3)", "(C.5)")[k] if op == "making" else ("(C.2)", "(C.4)", "(C.6)")[k]
            ours = np.array(st.chi) * 1e3
            ours[[j for j, nm in enumerate(st.names_before) if nm == "phi_sat_r"]] *= -1.0
            ref_v = np.array(printed, dtype=float)
            same_variable = st.removed == THESIS_REMOVED[k]
            dist = float(np.linalg.norm(ours - ref_v) / np.linalg.norm(ref_v))
            # how well the printed vector replicates our sensitivity of the removed variable
            G = histories[op][1][k]["G"]
            printed_ours = ref_v * 1e-3
            printed_ours[[j for j, nm in enumerate(st.names_before) if nm == "phi_sat_r"]] *= -1.0
            err_printed = float(np.max(np.abs(G[:, st.removed_index] - G @ printed_ours)))
            ctx.compare(
                f"{op}: replacement vector {eq} of pass {k + 1}, relative distance",
                0.25,
                dist if same_variable else None,
                "",
                criterion="at_most",
                source=f"Appendix C.1 {eq}",
                note=f"ours {[round(x) for x in ours]} ×1e-3 (φ_sat# sign flipped), thesis {list(printed)} "
                f"×1e-3; ours removes {st.removed}; the printed vector replicates our sensitivity of "
                f"it to {1e3 * err_printed:.2g} mA (ours: {1e3 * st.max_error:.2g} mA, χ_tol = 1 mA); "
                "the first pass agrees to 0.08-0.11, the later ones are judged at 0.25",
            )
        # (4.52)-(4.53): a full rank does not make the variables independent in practice
        obs = observability(par, 1e-3)
        ctx.compare(
            f"{op}: full-rank sensitivities, yet Algorithm 4.4 removes variables",
            "yes",
            "yes" if obs.rank == len(obs.names) and r.removed else "no",
            criterion="equal",
            source="Section 4.4.2, (4.52)-(4.53)",
            note=f"Jacobian over all {obs.samples} samples rank {obs.rank} of {len(obs.names)}; O of (4.53) "
            f"at {len(obs.names)} consecutive samples rank {obs.consecutive_rank} (relative tolerance "
            f"1e-9); rms effect per singular direction "
            + " ".join(f"{1e3 * x:.3g}" for x in obs.rms_effects)
            + f" mA, {obs.effective_rank} above χ_tol = 1 mA; Algorithm 4.4 keeps {len(r.kept)}",
        )
        ctx.compare(
            f"{op}: first three variables removed, in order",
            ", ".join(THESIS_REMOVED),
            ", ".join(r.removed[:3]),
            criterion="equal",
            source="Appendix C.1",
            note=f"POS reference weights ({w}); with Chapter 3's (1e6, 1, 1) k_eddy is not removable",
        )
        ctx.compare(
            f"{op}: d where Algorithm 4.4 stops by itself",
            THESIS_REDUCED_DIM,
            len(r.kept),
            criterion="equal",
            source="Section 4.5.1",
            note=f"ours also removes {', '.join(r.removed[3:]) or '–'}; the studies "
            f"stop at the thesis' d = {THESIS_REDUCED_DIM}",
        )
        # the other reading of the POS weights: Chapter 3's (1e6, 1, 1), which reproduces Table 3.3
        r3 = reduce_dimension(nominal_parametrization(op, weights=DEFAULT_WEIGHTS), 1e-3)
        ctx.compare(
            f"{op}: variables Algorithm 4.4 removes with Chapter 3's POS weights "
            f"({', '.join(f'{x:g}' for x in DEFAULT_WEIGHTS)})",
            ", ".join(THESIS_REMOVED),
            ", ".join(r3.removed) or "none",
            criterion="none",
            source="Appendix C.1 (both readings)",
            note=f"d = {len(r3.kept)}; with the run-to-run weights ({w}): {', '.join(r.removed)} "
            f"(d = {len(r.kept)}); the thesis names one table of weights for both chapters",
        )
        for k, st in enumerate(r.steps):
            rows.append(
                {
                    "operation": op,
                    "step": k + 1,
                    "removed": st.removed,
                    "max_error_A": st.max_error,
                    "norm": float(sum(c * c for c in st.chi) ** 0.5),
                    "chi_x1e3": " ".join(str(round(1e3 * c)) for c in st.chi),
                }
            )
    ctx.table("reduction_steps", rows)
    ctx.figure(
        plot_sensitivities(histories, "G"),
        "sensitivities",
        "Figs. C.1, C.3, C.5",
        "sensitivities of the input to the decision variables for d = 9, 8, 7: z_sp and k_sp# nearly "
        "equal, k_eddy very low; the remaining ones slightly augmented after each removal",
        None,
    )
    ctx.figure(
        plot_sensitivities(histories, "error"),
        "sensitivity_errors",
        "Figs. C.2, C.4, C.6",
        "errors of replicating the removed variable's sensitivity (R_c0, k_eddy, k_sp#) with the others: "
        "bounded by χ_tol = 1 mA",
        all(first_three_ok),
        note="the first three passes per operation; ours removes a fourth variable (see above)",
    )


def reduction_r2r(ctx):
    """Fig. C.7: R2R-BO with the full decision vector (d = 9) against the reduced one (d = 6)."""
    from .chapter4 import current_setup

    runs = ctx.pick(1, 20, 500)
    commutations = ctx.pick(6, 200, 200)
    sigmas = ctx.pick((1e-3,), (1e-3, 1e-2), (1e-3, 2e-3, 5e-3, 1e-2))
    judged = "none" if ctx.size == "smoke" else "equal"
    setups = {"d = 6": current_setup(), "d = 9": current_setup(reduce="none")}
    rows = []
    for sigma_p in sigmas:
        summaries = {}
        for label, setup in setups.items():
            tag = "" if label == "d = 6" else "d9_"  # d = 6 shares the Fig. 4.2 R2R-BO store
            summaries[label] = _r2r_summary(
                ctx,
                f"r2r_bo_{tag}{sigma_p:g}_{runs}x{commutations}",
                "bo",
                runs=runs,
                commutations=commutations,
                sigma_p=sigma_p,
                setup=setup,
            )
            rows += _final_rows(
                summaries[label], sigma_p=sigma_p, decision_vector=label, runs=runs, commutations=commutations
            )
        mk = {k: summaries[k]["making"]["mean"][-1] for k in summaries}
        br = {k: summaries[k]["breaking"]["mean"][-1] for k in summaries}
        better = mk["d = 6"] < mk["d = 9"]
        ctx.compare(
            f"σ_p = {sigma_p:g}, making: R2R-BO with d = 6 below d = 9 at j = {commutations}",
            "yes",
            "yes" if better else "no",
            criterion=judged,
            source="Fig. C.7",
            note=f"mean running cost d = 6 {mk['d = 6']:.3g}, d = 9 {mk['d = 9']:.3g} m²/s²",
        )
        ctx.compare(
            f'σ_p = {sigma_p:g}, breaking: mean running cost d = 9 / d = 6 ("quite similar")',
            1.0,
            br["d = 9"] / br["d = 6"],
            "",
            tolerance=0.5,
            criterion="relative" if judged == "equal" else "none",
            source="Fig. C.7",
            note=f"d = 6 {br['d = 6']:.3g}, d = 9 {br['d = 9']:.3g} m²/s²; tolerance ours (the thesis gives no number)",
        )
        plot = {f"R2R-BO, {k}": v for k, v in summaries.items()}
        ctx.figure_written_by(
            lambda path, s=plot, sp=sigma_p: plot_running_cost(s, path, f"σ_p = {sp:g}"),
            f"reduction_sigma_{sigma_p:g}",
            "Fig. C.7",
            "R2R-BO before (d = 9) and after (d = 6) the dimension reduction: similar in breaking, "
            "clearly better with d = 6 in making",
            better if judged == "equal" else None,
            note=f"{runs} runs × {commutations} commutations, σ_p = {sigma_p:g}; the d = 6 vector "
            "is Algorithm 4.4 stopped at the thesis' d = 6 (R_c0, k_eddy, k_sp# removed)",
        )
    ctx.table("running_cost_final", rows)
    # the other reading of the POS weights (Chapter 3's (1e6, 1, 1)): Algorithm 4.4 then keeps d = 7 / 8;
    # the reduced R2R-BO shares the store of Fig. 4.2's second reading. Shown, not judged.
    if ctx.size != "smoke":
        from ..design.optimal import DEFAULT_WEIGHTS

        wtxt = ", ".join(f"{x:g}" for x in DEFAULT_WEIGHTS)
        reduced, full = current_setup(weights=DEFAULT_WEIGHTS), current_setup(reduce="none", weights=DEFAULT_WEIGHTS)
        dims = {op: len(reduced["operations"][op]["active"]) for op in ("making", "breaking")}
        for sigma_p in (1e-3, 1e-2):
            s_red = _r2r_summary(
                ctx,
                f"r2r_w1_bo_{sigma_p:g}_{runs}x{commutations}",
                "bo",
                runs=runs,
                commutations=commutations,
                sigma_p=sigma_p,
                setup=reduced,
            )
            s_full = _r2r_summary(
                ctx,
                f"r2r_w1_bo_d9_{sigma_p:g}_{runs}x{commutations}",
                "bo",
                runs=runs,
                commutations=commutations,
                sigma_p=sigma_p,
                setup=full,
            )
            for op in ("making", "breaking"):
                a, b = s_red[op]["mean"][-1], s_full[op]["mean"][-1]
                ctx.compare(
                    f"σ_p = {sigma_p:g}, {op}: R2R-BO after Algorithm 4.4 (d = {dims[op]}) below d = 9 at "
                    f"j = {commutations}, Chapter 3's POS weights",
                    "yes",
                    "yes" if a < b else "no",
                    criterion="none",
                    source="Fig. C.7 (both readings)",
                    note=f"weights ({wtxt}); d = {dims[op]} {a:.3g}, d = 9 {b:.3g} m²/s² (ratio {b / a:.2f})",
                )


# ------------------------------------------------------------------------------------ Chapter 5


def smc_convergence(ctx):
    """Section 5.3.1, Fig. 5.2: the sufficient switching amplitude (5.38) and the infeasible 3 ms motion."""
    from .chapter5 import (
        THESIS_U_MAX_REQUIRED,
        convergence_study,
        reference_signal_sets,
    )

    study = convergence_study()
    rows = []
    for row in study["rows"]:
        tau = row["tau_mov"]
        rows.append({k: v for k, v in row.items() if not isinstance(v, (list, dict))})
        ref = THESIS_U_MAX_REQUIRED.get(round(tau, 9))
        if ref is not None:
            ctx.compare(
                f"required u_max, τ_mov = {tau * 1e3:g} ms",
                ref,
                row["u_max_required"],
                "V",
                0.10,
                source="Section 5.3.1",
                note="(5.38)-(5.41), Table 3.1 with z_max = 1.4 mm",
            )
        else:
            ctx.compare(
                f"τ_mov = {tau * 1e3:g} ms feasible",
                "no",
                "yes" if row["feasible"] else "no",
                criterion="equal",
                source="Section 5.3.1",
                note="infeasible: required magnetic force changes sign in breaking",
            )
    ctx.table("convergence", rows)
    fig = plot_reference_signals(reference_signal_sets())
    by_tau = {round(r["tau_mov"], 9): r for r in study["rows"]}
    holds = (
        (not by_tau[3e-3]["feasible"])
        and by_tau[4e-3]["feasible"]
        and by_tau[5e-3]["feasible"]
        and by_tau[4e-3]["u_max_required"] > by_tau[5e-3]["u_max_required"]
    )
    ctx.figure(
        fig,
        "reference_signals",
        "Fig. 5.2",
        "reference position, velocity, acceleration, magnetic force, B_a and voltage for τ_mov = 3, 4, "
        "5 ms; the 3 ms breaking motion needs a repulsive force (infeasible) and the bound falls as τ_mov grows",
        holds,
    )


def uncontrolled_velocities(ctx):
    """Section 5.3.2: impact velocities of the uncontrolled 50 V / 0 V square wave."""
    from ..model.forces import restitution_coefficient
    from .chapter5 import uncontrolled_baseline
    from .published import THESIS_UNCONTROLLED

    b = uncontrolled_baseline()
    for op in ("making", "breaking"):
        ctx.compare(
            f"uncontrolled {op} contact velocity",
            THESIS_UNCONTROLLED[op],
            b[op],
            "m/s",
            0.05,
            source="Section 5.3.2",
            note="RAM-FK, Table 3.1, z_max = 1.4 mm",
        )
    ctx.table(
        "uncontrolled",
        [
            {"operation": op, "contact_velocity": b[op], "thesis": THESIS_UNCONTROLLED[op]}
            for op in ("making", "breaking")
        ],
    )
    # beyond the thesis' models (γ = 0): a restitution that depends on the impact speed, (2.25) with
    # γ(v) = γ (|v|/v_y)^(-1/4) above v_y; bounces and impact losses of the same 50 V making
    from ..sim import simulate
    from .chapter5 import chapter5_actuator

    rows = []
    for gamma in (0.3, 0.6):
        for v_y in (0.0, 1.0, 0.2, 0.05):
            a = chapter5_actuator().with_overrides(gamma=gamma, gamma_yield_speed=v_y)
            r = simulate(a, 50.0, operation="making", t_end=12e-3, rtol=1e-9)
            eb = r.energy_balance()
            rows.append(
                {
                    "gamma": gamma,
                    "gamma_yield_speed": v_y,
                    "first_impact_velocity": r.contacts[0].velocity,
                    "first_rebound_velocity": -r.contacts[0].velocity
                    * restitution_coefficient(gamma, abs(r.contacts[0].velocity), v_y),
                    "bounces": r.bounces,
                    "impact_loss_J": eb["impact"],
                    "energy_relative_residual": eb["relative_residual"],
                }
            )
    ctx.table("restitution_bounces", rows)
    for gamma in (0.3, 0.6):
        sel = [r for r in rows if r["gamma"] == gamma]
        ctx.compare(
            f"uncontrolled making, γ = {gamma:g}: bounces with constant γ / v_y = 1, 0.2, 0.05 m/s",
            None,
            " / ".join(str(r["bounces"]) for r in sel),
            criterion="none",
            source="(2.25) with γ(v), beyond the thesis",
            note="first rebound "
            + ", ".join(f"{r['first_rebound_velocity']:.3f}" for r in sel)
            + " m/s; the energy balance closes to "
            + f"{max(abs(r['energy_relative_residual']) for r in sel):.1e} (relative)",
        )


def smc_sampling(ctx):
    """Section 5.3.2, Figs. 5.3-5.4: equivalent contact velocity against the sampling period."""
    from .chapter5 import sampling_rate_sweep

    periods = ctx.pick(
        (1e-5, 1e-4),
        (1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 5e-5, 1e-4),
        (1e-6, 2e-6, 3e-6, 5e-6, 7e-6, 1e-5, 2e-5, 3e-5, 5e-5, 7e-5, 1e-4),
    )
    keep = [p for p in (1e-6, 1e-5, 1e-4) if p in periods]
    sweep = sampling_rate_sweep(sample_periods=periods, keep=keep)
    rows = sweep["rows"]
    ctx.table("sampling_sweep", rows)
    base = sweep["baseline"]
    slow = [r for r in rows if abs(r["sample_period"] - 1e-4) < 1e-12][0]
    better = slow["v_c_eq_making"] < abs(base["making"]) and slow["v_c_eq_breaking"] < abs(base["breaking"])
    fast = [r for r in rows if abs(r["sample_period"] - 1e-5) < 1e-12][0]
    ctx.compare(
        "10 kHz SMC beats the uncontrolled impacts (both operations)",
        "yes",
        "yes" if better else "no",
        criterion="equal",
        source="Section 5.3.2",
    )
    ctx.compare(
        "v_c,eq at 100 kHz (T_s = 10 µs)",
        None,
        fast["v_c_eq"],
        "m/s",
        criterion="none",
        source="Fig. 5.3",
        note="the thesis gives no number, only 'very good, especially in making'",
    )
    # v_c,eq ≈ 0 may mean a soft landing or no landing: at fast rates the making hovers above z_min
    for r in rows:
        for op in ("making", "breaking"):
            touched = bool(r[f"landed_{op}"])
            delay = r[f"touch_delay_{op}"]
            ctx.compare(
                f"{op} at T_s = {r['sample_period'] * 1e6:g} µs: the armature touched its stop",
                None,
                "yes" if touched else "no",
                criterion="none",
                source="Fig. 5.3",
                note=f"v_c,eq {r[f'v_c_eq_{op}']:.4g} m/s; residual gap at the window's end "
                f"{r[f'residual_gap_{op}'] * 1e6:.3g} µm; "
                + (
                    "never touched within the window (v_c,eq counts no landing)"
                    if not touched
                    else f"touched {abs(delay) * 1e3:.3g} ms {'after' if delay >= 0 else 'before'} the "
                    "reference motion ended"
                ),
            )
    fig = plot_sampling_sweep(sweep)
    monotone = all(b["v_c_eq"] >= a["v_c_eq"] * 0.8 for a, b in zip(rows, rows[1:]))
    ctx.figure(
        fig,
        "sampling_sweep",
        "Fig. 5.3",
        "equivalent contact velocity grows with the sampling period; very good at 100 kHz (especially "
        "making), still better than uncontrolled at 10 kHz",
        better and monotone,
        note="under the thesis' law with a zero-order hold the making operation ends hovering a fraction "
        "of a µm above z_min at fast rates (no impact), see docs",
    )
    if sweep.get("results"):
        fig = plot_closed_loop_states(sweep["results"])
        ctx.figure(
            fig,
            "states",
            "Fig. 5.4",
            "position, velocity and flux at 1 MHz (almost perfect tracking), 100 kHz (slight error) and "
            "10 kHz (flux ripple, larger errors and impacts)",
            fast["max_tracking_error_relative"] < slow["max_tracking_error_relative"],
        )


# ------------------------------------------------------------------------------------ Chapter 6


def _core_constants(ctx, ref, model):
    """Table 6.2's R_c0# and λ_sat of (6.40): the default fit (every sample of the reference) beside
    the choices the thesis leaves open, to show which moves them and by how much: the samples the fit
    weighs (the RAM-JA reference is hysteretic, (6.40) is not) and the hold voltage of the reference
    (not given in the thesis); the record's length and pre-motion barely move them (measured)."""
    import numpy as np

    from ..estimation.fit import fit_core_reluctance
    from .chapter6 import nominal_estimator_model, reference_cycle
    from .published import THESIS_TABLE_6_2_CORE as T

    z, lam, cur = ref.normalized_position(), ref.flux_linkage(), ref.current
    rising = np.gradient(lam) > 0
    half = ref.time < 0.5 * ref.time[-1]
    variants = {
        "every sample (the default)": None,
        "rising-flux samples": rising,
        "falling-flux samples": ~rising,
        "the making half": half,
        "the breaking half": ~half,
    }
    rows = []
    for label, mask in variants.items():
        f = (
            fit_core_reluctance(model, z, lam, cur)
            if mask is None
            else fit_core_reluctance(model, z[mask], lam[mask], cur[mask])
        )
        rows.append(
            {
                "variant": f"fit to {label}",
                "R_c0": f.R_c0,
                "lambda_sat": f.lambda_sat,
                "rms_residual_A": f.rms_residual,
                "samples": f.n_samples,
            }
        )
    for margin in (1.2, 2.0, 3.0):
        r = reference_cycle(ref.actuator, hold_margin=margin)
        _, f = nominal_estimator_model(r, return_fit=True)
        rows.append(
            {
                "variant": f"hold voltage {margin:g} x the gap's static current (default 1.5)",
                "R_c0": f.R_c0,
                "lambda_sat": f.lambda_sat,
                "rms_residual_A": f.rms_residual,
                "samples": f.n_samples,
            }
        )
    ctx.table("table_6_2_core_constants", rows)
    lo, hi = min(r["R_c0"] for r in rows), max(r["R_c0"] for r in rows)
    best = min(rows, key=lambda r: abs(r["R_c0"] - T["R_c0"]))
    ctx.compare(
        "Table 6.2 R_c0# of (6.40), fitted to the reference",
        T["R_c0"],
        rows[0]["R_c0"],
        "1/H",
        criterion="none",
        source="Table 6.2",
        note=f"not judged: the fit of an anhysteretic (6.40) to a hysteretic RAM-JA reference depends on the "
        f"samples it weighs and on the reference's hold voltage, which the thesis does not give: "
        f"{lo:.2f} .. {hi:.2f} 1/H over the variants of the table, closest {best['R_c0']:.2f} "
        f"({best['variant']})",
    )
    ctx.compare(
        "Table 6.2 λ_sat of (6.40), fitted to the reference",
        T["lambda_sat"],
        rows[0]["lambda_sat"],
        "Wb",
        criterion="none",
        source="Table 6.2",
        note="not judged, for the same reason: the variants of the table span "
        f"{min(r['lambda_sat'] for r in rows):.4f} .. {max(r['lambda_sat'] for r in rows):.4f} Wb",
    )


def estimation_study(ctx):
    """Figs. 6.2-6.4: reference data, the Monte Carlo comparison of EKF, ERTSS and the two ablations
    over the parameter-error interval Δε, and the worst ERTSS case."""
    from .chapter6 import (
        ESTIMATORS,
        OPERATIONS,
        nominal_estimator_model,
        reference_cycle,
        sweep,
        worst_case_estimates,
    )

    deltas = ctx.pick((0.1,), (1e-3, 0.1, 0.3), (1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3))
    n_runs = ctx.pick(100, 2000, 10_000)
    q_kw = ctx.pick(
        {"q_method": "residual"}, {"q_method": "search", "tune_runs": 32}, {"q_method": "search", "tune_runs": 64}
    )
    judged = "none" if ctx.size == "smoke" else "equal"  # smoke: residual Q and 200 runs, not judged
    ref = reference_cycle()
    model = nominal_estimator_model(ref)
    ctx.figure(
        plot_reference_cycle(ref),
        "reference",
        "Fig. 6.2",
        "RAM-JA tracking 4 ms quintic making and breaking motions: position, current, velocity, contact "
        "state, φ-F_c hysteresis loop and the coil voltage that produces them",
        None,
        note="the voltage is ours (flux-ramp design, see thesis/chapter6.py); the thesis does not give it",
    )
    _core_constants(ctx, ref, model)
    results = sweep(deltas, n_runs, 0, reference=ref, model=model, **q_kw)
    rows = []
    all_hold = True
    for r in results:
        summ = r.summary()
        for op in OPERATIONS:
            pos = {e: summ[e][op]["mean_nrmse_position"] for e in ESTIMATORS}
            rows.append(
                {
                    "delta_eps": r.delta_eps,
                    "operation": op,
                    "runs": r.n_runs,
                    **{f"{e}_position": pos[e] for e in ESTIMATORS},
                    **{f"{e}_velocity": summ[e][op]["mean_nrmse_velocity"] for e in ESTIMATORS},
                    **{f"{e}_diverged": summ[e][op]["diverged_runs"] for e in ESTIMATORS},
                }
            )
            lowest = min(pos, key=pos.get)
            ekf_high = pos["ekf"] >= 0.9 * max(pos.values())
            ctx.compare(
                f"Δε = {r.delta_eps:g}, {op}: ERTSS has the lowest mean position NRMSE",
                "ertss",
                lowest,
                criterion=judged,
                source="Fig. 6.3",
                note=", ".join(f"{e} {v:.4f}" for e, v in pos.items()),
            )
            ctx.compare(
                f"Δε = {r.delta_eps:g}, {op}: EKF has the highest (or close) position NRMSE",
                "yes",
                "yes" if ekf_high else "no",
                criterion=judged,
                source="Fig. 6.3",
            )
            # the velocity errors (Figs. 6.3c-d): the same ordering, and larger than the position errors
            vel = {e: summ[e][op]["mean_nrmse_velocity"] for e in ESTIMATORS}
            lowest_v = min(vel, key=vel.get)
            ekf_high_v = vel["ekf"] >= 0.9 * max(vel.values())
            ctx.compare(
                f"Δε = {r.delta_eps:g}, {op}: ERTSS has the lowest mean velocity NRMSE",
                "ertss",
                lowest_v,
                criterion=judged,
                source="Fig. 6.3",
                note=", ".join(f"{e} {v:.4f}" for e, v in vel.items()),
            )
            ctx.compare(
                f"Δε = {r.delta_eps:g}, {op}: EKF has the highest (or close) velocity NRMSE",
                "yes",
                "yes" if ekf_high_v else "no",
                criterion=judged,
                source="Fig. 6.3",
            )
            larger = all(vel[e] > pos[e] for e in ESTIMATORS)
            ctx.compare(
                f"Δε = {r.delta_eps:g}, {op}: velocity NRMSE larger than position NRMSE, every estimator",
                "yes",
                "yes" if larger else "no",
                criterion=judged,
                source="Section 6.4.4",
                note="the thesis: 'the velocity errors are consistently larger'",
            )
            all_hold = all_hold and lowest == "ertss" and ekf_high and lowest_v == "ertss" and ekf_high_v
    ctx.table("nrmse", rows)
    ctx.figure(
        plot_estimation_sweep(results),
        "sweep",
        "Fig. 6.3",
        "mean position and velocity NRMSE against Δε: ERTSS lowest in both operations for every Δε, the "
        "EKF highest, each ablation in between",
        all_hold if judged == "equal" else None,
        note=f"{n_runs} runs per Δε, Q tuned per estimator, Δε and operation ({q_kw['q_method']})",
    )
    # Section 6.4.2 ends each smoothing interval at the last motion sample; the default ends it at the
    # landing sample (the sample that carries the position information of the contact). Both shown.
    reset = sweep(deltas, n_runs, 0, reference=ref, model=model, landing="reset", **q_kw)
    rows_reset = []
    for r_default, r in zip(results, reset):
        sd, sr = r_default.summary(), r.summary()
        for op in OPERATIONS:
            pos = {e: sr[e][op]["mean_nrmse_position"] for e in ESTIMATORS}
            vel = {e: sr[e][op]["mean_nrmse_velocity"] for e in ESTIMATORS}
            rows_reset.append(
                {
                    "delta_eps": r.delta_eps,
                    "operation": op,
                    "runs": r.n_runs,
                    **{f"{e}_position": pos[e] for e in ESTIMATORS},
                    **{f"{e}_velocity": vel[e] for e in ESTIMATORS},
                    **{f"{e}_diverged": sr[e][op]["diverged_runs"] for e in ESTIMATORS},
                }
            )
            ctx.compare(
                f"Δε = {r.delta_eps:g}, {op}: ERTSS position / velocity NRMSE, smoothing to the last "
                f"motion sample (Section 6.4.2's reading)",
                None,
                f"{pos['ertss']:.4f} / {vel['ertss']:.4f}",
                criterion="none",
                source="Section 6.4.2",
                note=f"to the landing sample (the default): {sd['ertss'][op]['mean_nrmse_position']:.4f} / "
                f"{sd['ertss'][op]['mean_nrmse_velocity']:.4f}; lowest position NRMSE under this "
                f"reading: {min(pos, key=pos.get)}",
            )
    ctx.table("nrmse_smoothing_to_last_motion_sample", rows_reset)
    ctx.figure(
        plot_estimation_sweep(reset),
        "sweep_last_motion_sample",
        "Fig. 6.3",
        "the same comparison with each smoothing interval ended at the last motion sample, as Section 6.4.2 reads",
        None,
        note="the figure above ends it at the landing sample (the default)",
    )
    worst = results[-1] if len(results) == 1 else min(results, key=lambda r: abs(r.delta_eps - 0.1))
    wc = worst_case_estimates(worst, ref, model)
    ctx.figure(
        plot_worst_case(wc),
        "worst_case",
        "Fig. 6.4",
        "the worst ERTSS run: the EKF drifts during the motion while the smoother is pulled back to the "
        "known contact positions",
        None,
        note=f"Δε = {worst.delta_eps:g}, run {wc['worst_case']['run']}",
    )


# ------------------------------------------------------------------------------------ beyond the thesis


def _flat_rows(study):
    out = []
    for r in list(study["rows"]) + list(study.get("diagnosis", [])):
        base = {
            k: r.get(k)
            for k in (
                "row",
                "sample_rate",
                "delta_eps",
                "runs",
                "plant_failed",
                "estimate_diverged",
                "stopped_by_divergence",
            )
        }
        for op in ("making", "breaking"):
            base.update({f"{op}_{k}": v for k, v in r[op].items()})
        out.append(base)
    return out


def sensorless_smc(ctx):
    """Beyond the thesis: the Chapter 5 law on a real-time EKF estimate (Chapter 6) from coil voltage
    and current, against the uncontrolled pulse, open-loop POS and exact-state SMC on the same valves."""
    from .sensorless import comparison, findings

    kw = ctx.pick(
        dict(n_valves=8, rates=(100e3,), delta_eps=(0.01,), open_loop=False, diagnosis=False, tuning_valves=2),
        dict(n_valves=48, rates=(50e3, 100e3), delta_eps=(0.01, 0.1), tuning_valves=4),
        dict(n_valves=1000),
    )
    study = comparison(**kw)
    ctx.table("rows", _flat_rows(study))
    ctx.table(
        "tuning",
        [
            {
                "sample_rate": t["sample_rate"],
                "delta_eps": t["delta_eps"],
                "plant": t["plant"],
                **{f"{op}_{k}": v for op in ("making", "breaking") for k, v in t["Q"][op].items()},
            }
            for t in study["tuning"]
        ],
    )
    f = findings(study)
    key = next((k for k in f if k.startswith("100 kHz, delta_eps 0.01")), None)
    if key:
        ctx.compare(
            "100 kHz, Δε = 0.01: sensorless breaking mean v_c,eq",
            None,
            f[key]["breaking_mean"],
            "m/s",
            criterion="none",
            source="issue target: below open-loop POS, within 3x of exact-state SMC",
            note=f"below POS: {f[key]['below_pos']}, ratio to exact-state SMC: {f[key]['ratio_to_exact']}",
        )
    diverged = sum(r["estimate_diverged"] for r in study["rows"] if r["row"] == "SMC estimate")
    ctx.compare(
        "sensorless runs whose estimate diverged (excluded, counted)",
        None,
        diverged,
        "runs",
        criterion="none",
        source="beyond the thesis",
    )
    ctx.figure(
        plot_sensorless_comparison(study),
        "comparison",
        "beyond the thesis",
        "v_c,eq per operation of exact-state and sensorless SMC against the sample rate, with the open-loop rows",
        None,
        note=f"{study['settings']['n_valves']} perturbed valves, the same in every row",
    )


def search_comparison(ctx):
    """Beyond the thesis: the R2R-BO→NM hybrid and the sensitivity-based searches (arXiv:2311.03300,
    arXiv:2404.00036) against R2R-BO/NM/PS on Fig. 4.2's setting, the same plants and seeds."""
    from .chapter4 import current_setup
    from .search_comparison import COMPARED_SEARCHES, SWEEP_VARIANTS, comparison_rows, criteria, hybrid_sweep

    runs = ctx.pick(1, 20, 500)  # quick: the ch4_r2r stores of bo, nm, ps are reused (same names)
    commutations = ctx.pick(6, 200, 200)
    sigmas = ctx.pick((1e-3,), (1e-3, 1e-2), (1e-3, 1e-2))
    judged = "none" if ctx.size == "smoke" else "equal"
    setup = current_setup()
    summaries = {}
    for sigma_p in sigmas:
        summaries[sigma_p] = {
            search: _r2r_summary(
                ctx,
                f"r2r_{search}_{sigma_p:g}_{runs}x{commutations}",
                search,
                runs=runs,
                commutations=commutations,
                sigma_p=sigma_p,
                setup=setup,
            )
            for search in COMPARED_SEARCHES
        }
    study = {
        "settings": {"runs": runs, "commutations": commutations, "sigma_ps": list(sigmas)},
        "summaries": summaries,
        "search_time": {sp: {k: None for k in COMPARED_SEARCHES} for sp in sigmas},
    }
    ctx.table("running_cost_final", comparison_rows(study))
    J = commutations
    for sigma_p in sigmas:
        per = summaries[sigma_p]
        for op in ("making", "breaking"):
            h, b, n = (per[k][op]["mean"][-1] for k in ("hybrid", "bo", "nm"))
            ctx.compare(
                f"σ_p = {sigma_p:g}, {op}: R2R-BO→NM below R2R-BO and R2R-NM at j = {J}",
                "yes",
                "yes" if h < b and h < n else "no",
                criterion=judged,
                source="issue target (Chapter 7 outlook)",
                note=f"mean running cost hybrid {h:.3g}, BO {b:.3g}, NM {n:.3g} m²/s² ({runs} runs)",
            )
    fast = criteria(study).get("best_new_reaches_bo_in_half")
    if fast is not None:
        ctx.compare(
            f"σ_p = 1e-3: commutations the best new search needs to reach R2R-BO's j = {J} cost, "
            "the later of making and breaking",
            J // 2,
            fast["commutations"] if fast["commutations"] is not None else f"never within {J}",
            "commutations",
            criterion="none" if ctx.size == "smoke" else "at_most",
            source="issue target (at most 100 of 200, both operations)",
            note=f"best: {fast['best']}; per search and operation: "
            + "; ".join(
                f"{k} " + ", ".join(f"{op} {'never' if v is None else v}" for op, v in r.items())
                for k, r in fast["detail"].items()
            ),
        )
    if ctx.size == "full":
        ctx.table("hybrid_sweep", hybrid_sweep(({},) + SWEEP_VARIANTS, runs=50, setup=setup))
    ctx.figure_written_by(
        lambda path: plot_search_comparison(study, path),
        "running_cost",
        "beyond the thesis",
        "mean and 25-75 % band of the running average cost (4.76) of every search on the same plants; "
        "the dotted line is R2R-BO's mean at the last commutation",
        None,
        note=f"{runs} runs × {commutations} commutations",
    )


def core_parts_study(ctx):
    """Beyond the thesis: a core of two parts with their own saturation (2.11) against one part, RAM-FK
    and RAM-JA, four-pulse input; the criterion is the energy balance of both simulators."""
    from .core_parts import ENERGY_TOLERANCE, PATH_TOLERANCE, comparison

    study = comparison()
    ctx.table("rows", study["rows"])
    for row in study["rows"]:
        label = f"RAM-{row['model'].upper()}, {row['core']}"
        ctx.compare(
            f"energy-balance |relative residual|, compiled, {label}",
            ENERGY_TOLERANCE,
            abs(row["energy_residual"]),
            criterion="at_most",
            source="beyond the thesis: docs/automaton.md energy bookkeeping",
            note=f"first contact {row['first_contact_time'] * 1e3:.4f} ms at {row['first_contact_velocity']:.4f} m/s, "
            f"{row['contacts']} contacts, peak flux {row['peak_flux'] * 1e6:.3f} µWb",
        )
        if "reference_energy_residual" in row:
            ctx.compare(
                f"energy-balance |relative residual|, scipy reference, {label}",
                ENERGY_TOLERANCE,
                abs(row["reference_energy_residual"]),
                criterion="at_most",
                source="beyond the thesis: docs/automaton.md energy bookkeeping",
            )
            ctx.compare(
                f"first contact time, compiled against scipy, |relative difference|, {label}",
                PATH_TOLERANCE,
                abs(row["path_contact_difference"]),
                criterion="at_most",
                source="beyond the thesis: two independent simulators",
            )
    by = {(r["model"], r["core"]): r for r in study["rows"]}
    for model in ("fk", "ja"):
        one, two = by[(model, "one part")], by[(model, "two parts")]
        ctx.compare(
            f"RAM-{model.upper()}: first contact, two parts against one part",
            None,
            (two["first_contact_time"] - one["first_contact_time"]) * 1e3,
            "ms",
            criterion="none",
            source="beyond the thesis (illustrative split of the Chapter 2 core)",
            note=f"contact velocity {one['first_contact_velocity']:.4f} -> {two['first_contact_velocity']:.4f} m/s, "
            f"peak current {one['peak_current']:.4f} -> {two['peak_current']:.4f} A",
        )
    results = study["results"]
    ctx.figure(
        plot_model_responses(
            {f"{m}/{c}": r for (m, c), r in results.items()},
            labels={f"{m}/{c}": f"RAM-{m.upper()}, {c}" for (m, c) in results},
            title="Four-pulse input: core of one part against two parts (2.11)",
        ),
        "responses",
        "beyond the thesis",
        "current, flux and position of the Chapter 2 valve with a one-part and a two-part core, RAM-FK and RAM-JA",
        None,
        note="two parts: preset two-part-core-valve (plunger and yoke of different steels)",
    )


def _coil_learning(ctx):
    """Beyond the thesis: R2R from the coil signals alone (smoother cost, model-adaptive R2R)."""
    from .coil_learning import coil_learning_report

    coil_learning_report(ctx)


STUDIES = [
    Study("ch2_four_pulse", "2", "Four-pulse simulation and run times (Section 2.5.3, Fig. 2.10)", four_pulse),
    Study("ch2_gap_fit", "2", "Gap reluctance fit (Table 2.3, (2.94)-(2.97))", gap_fit),
    Study("ch2_models", "2", "Model comparison on RAM-GP records (Table 2.5, Fig. 2.9)", model_comparison),
    Study("ch2_identifiability", "2", "Structural identifiability (Section 2.4.2)", identifiability_ranks),
    Study("ch3_table_3_3", "3", "Optimal trajectories: Table 3.3", table_3_3),
    Study("ch3_sigma_z", "3", "σ_z sweep and phase portraits (Figs. 3.4-3.5)", sigma_z_and_portraits),
    Study("ch3_open_loop", "3", "Open-loop Monte Carlo (Figs. 3.7-3.8)", open_loop_monte_carlo, uses_monte_carlo=True),
    Study("ch4_input", "4", "Run-to-run input function (Section 4.5.1, Fig. 4.1)", r2r_input),
    Study("ch4_r2r", "4", "Run-to-run searches compared (Fig. 4.2)", r2r_comparison, uses_monte_carlo=True),
    Study(
        "ch4_experiment",
        "4",
        "Simulated counterpart of the experiments (Section 4.5.4, Fig. 4.3)",
        r2r_experiment,
        uses_monte_carlo=True,
    ),
    Study("ch5_convergence", "5", "Sliding-mode convergence bound (Section 5.3.1, Fig. 5.2)", smc_convergence),
    Study("ch5_uncontrolled", "5", "Uncontrolled impact velocities (Section 5.3.2)", uncontrolled_velocities),
    Study("ch5_sampling", "5", "Sampling-rate study (Section 5.3.2, Figs. 5.3-5.4)", smc_sampling),
    Study(
        "ch6_estimation",
        "6",
        "Position estimation: EKF, ERTSS and ablations (Figs. 6.2-6.4)",
        estimation_study,
        uses_monte_carlo=True,
    ),
    Study(
        "appB_voltage_r2r",
        "B",
        "Run-to-run voltage control (Appendix B, Figs. B.3-B.4)",
        voltage_r2r,
        uses_monte_carlo=True,
    ),
    Study("appC_reduction", "C", "Dimension reduction, Algorithm 4.4 (Appendix C.1)", dimension_reduction),
    Study(
        "appC_r2r",
        "C",
        "R2R-BO with d = 9 against d = 6 (Appendix C.2, Fig. C.7)",
        reduction_r2r,
        uses_monte_carlo=True,
    ),
    Study("x_sensorless", "X", "Sensorless sliding-mode control on a real-time EKF estimate", sensorless_smc),
    Study(
        "x_searches",
        "X",
        "Fewer commutations: R2R-BO→NM and the sensitivity-based searches",
        search_comparison,
        uses_monte_carlo=True,
    ),
    Study(
        "x_coil_learning",
        "X",
        "Run-to-run control from the coil signals: smoother-based cost, model-adaptive R2R",
        _coil_learning,
        uses_monte_carlo=True,
    ),
    Study("x_core_parts", "X", "Cores of several parts with their own saturation (2.11)", core_parts_study),
]
