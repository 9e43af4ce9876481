"""Chapter 5 studies: convergence bounds (Section 5.3.1) and the sampling-rate study (Section 5.3.2).

* :func:`chapter5_actuator` - the Chapter 3 solenoid valve of Table 3.1 with z_max = 1.4 mm
  (Section 5.3.1: "to be consistent with Chapter 4").
* :func:`convergence_study` - the bound (5.38) for τ_mov = 3, 4, 5 ms beside the thesis' values.
* :func:`uncontrolled_baseline` - the 50 V / 0 V square-wave impacts the thesis compares with.
* :func:`sampling_rate_sweep` - contact velocities and the equivalent contact velocity (5.42) of
  the sampled-data sliding-mode loop for sampling periods from 1 µs to 100 µs (Fig. 5.3).
* :func:`reference_signal_sets` - the reference signals of Fig. 5.2 for several motion durations.

The figures of the kind of Figs. 5.2, 5.3 and 5.4 are :func:`softlanding.plotting.plot_reference_signals`,
:func:`~softlanding.plotting.plot_sampling_sweep` and :func:`~softlanding.plotting.plot_closed_loop_states`.

Every result is a plain dict of floats/lists, ready for ``json.dumps``.
"""

from __future__ import annotations

import math
import time
from typing import Iterable, Mapping, Sequence

from .published import THESIS_U_MAX_REQUIRED, THESIS_UNCONTROLLED

#: Sampling periods of the sweep [s]: 1 µs to 100 µs, three per decade.
DEFAULT_SAMPLE_PERIODS = (1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 5e-5, 1e-4)


def chapter5_actuator(**overrides):
    """Table 3.1 valve with z_max = 1.4e-3 m (Section 5.3.1), plus optional ``overrides``."""
    from ..model import preset

    return preset("thesis-table-3.1").with_overrides(z_max=1.4e-3, **overrides)


def _finite_or_none(x):
    return float(x) if x is not None and math.isfinite(x) else None


# ------------------------------------------------------------------------------ convergence
def convergence_study(actuator=None, tau_movs: Sequence[float] = (3e-3, 4e-3, 5e-3), **bound_kw) -> dict:
    """The sufficient amplitude (5.38) for several motion durations, with (5.40)-(5.41) defaults.

    Returns
    -------
    dict
        ``rows``: one dict per τ_mov with ``tau_mov`` [s], ``u_max_required`` [V] (None if
        infeasible), ``feasible``, ``infeasible_operations``, ``max_abs_u_ref`` [V],
        ``min_abs_Ba``, ``thesis`` [V] and ``relative_difference``; ``parameters``: the
        actuator parameters used.
    """
    from ..control.sliding_mode import convergence_bound
    from ..design.polynomial import quintic_cycle

    act = chapter5_actuator() if actuator is None else actuator
    rows = []
    params = None
    for tau in tau_movs:
        b = convergence_bound(act, quintic_cycle(tau, actuator=act), **bound_kw)
        params = b.parameters
        ref = THESIS_U_MAX_REQUIRED.get(round(tau, 9))
        rows.append(
            {
                "tau_mov": tau,
                "u_max_required": _finite_or_none(b.u_max_required),
                "feasible": b.feasible,
                "infeasible_operations": b.infeasible_operations,
                "max_abs_u_ref": _finite_or_none(b.max_abs_u_ref),
                "min_abs_Ba": b.min_abs_Ba,
                "eps_max": b.eps_max,
                "max_F_mag_ref": b.max_F_mag_ref,
                "thesis": ref,
                "relative_difference": (b.u_max_required - ref) / ref if (ref and b.feasible) else None,
            }
        )
    return {"rows": rows, "parameters": params, "settings": dict(bound_kw)}


# ------------------------------------------------------------------------------ baseline
def uncontrolled_baseline(actuator=None, u_on: float = 50.0, u_off: float = 0.0, t_end: float = 20e-3) -> dict:
    """Impact velocities of the uncontrolled square wave (Section 5.3.2): u_on from rest on z_max
    (making), u_off from the u_on steady state on z_min (breaking) [m/s]."""
    from ..sim import simulate

    act = chapter5_actuator() if actuator is None else actuator
    mk = simulate(act, u_on, operation="making", t_end=t_end, record=False)
    br = simulate(act, u_off, operation="breaking", hold_voltage=u_on, t_end=t_end, record=False)
    return {
        "making": mk.first_contact.velocity if mk.contacts else None,
        "breaking": br.first_contact.velocity if br.contacts else None,
        "making_equivalent": mk.equivalent_contact_velocity(),
        "breaking_equivalent": br.equivalent_contact_velocity(),
        "u_on": u_on,
        "u_off": u_off,
        "thesis": dict(THESIS_UNCONTROLLED),
    }


# ------------------------------------------------------------------------------ sampling sweep
def closed_loop_row(result) -> dict:
    """One row of the sweep table from a :class:`~softlanding.control.ClosedLoopResult`."""
    s = result.summary()
    mk = s["operations"].get("making", {})
    br = s["operations"].get("breaking", {})
    motion_end = {op.kind: op.tf for op in result.trajectory.operations}

    def touch_delay(kind, o):
        # the landing impact's time after the reference motion ended [s]; None: it never touched
        return None if o.get("contact_time") is None else o["contact_time"] - motion_end[kind]

    return {
        "sample_period": result.sample_period,
        "sample_rate": 1.0 / result.sample_period,
        "v_c_making": mk.get("contact_velocity"),
        "v_c_breaking": br.get("contact_velocity"),
        "landed_making": mk.get("landed"),
        "landed_breaking": br.get("landed"),
        "v_c_eq_making": mk.get("equivalent_contact_velocity"),
        "v_c_eq_breaking": br.get("equivalent_contact_velocity"),
        "v_c_eq": s["equivalent_contact_velocity"],
        "n_contacts_making": mk.get("n_contacts"),
        "n_contacts_breaking": br.get("n_contacts"),
        "residual_gap_making": mk.get("residual_gap"),
        "residual_gap_breaking": br.get("residual_gap"),
        "touch_delay_making": touch_delay("making", mk) if mk else None,
        "touch_delay_breaking": touch_delay("breaking", br) if br else None,
        "max_tracking_error": s["max_tracking_error"],
        "max_tracking_error_relative": s["max_tracking_error_relative"],
        "max_velocity_error": s["max_velocity_error"],
        "wall_time": s["wall_time"],
    }


def sampling_rate_sweep(
    actuator=None,
    *,
    tau_mov: float = 4e-3,
    u_max: float = 50.0,
    sample_periods: Iterable[float] = DEFAULT_SAMPLE_PERIODS,
    rho1: float = 3000.0,
    rho2: float = 3000.0,
    nonnegative_current: bool = False,
    land_after_motion: bool = False,
    record_interval: float | None = 1e-6,
    rtol: float = 1e-8,
    keep: Sequence[float] = (),
    baseline: bool = True,
) -> dict:
    """Sampling-rate study of Section 5.3.2 (Fig. 5.3).

    The quintic cycle of τ_mov (default 4 ms) is tracked by the sliding-mode controller with
    amplitude u_max (default 50 V) and (5.40) poles, sampled with each period T_s.

    Parameters
    ----------
    actuator : ActuatorParameters, optional
        Default :func:`chapter5_actuator`.
    tau_mov, u_max, rho1, rho2 : float
        Motion duration [s], amplitude [V], poles [1/s].
    sample_periods : iterable of float
        T_s values [s].
    nonnegative_current, land_after_motion : bool
        Controller options, see :class:`~softlanding.control.SlidingModeController`.
    record_interval : float, optional
        Record the state every ``record_interval`` [s] inside each sampling period (the input is
        still held over T_s); None records only the sampling instants.
    keep : sequence of float
        Sampling periods whose full :class:`ClosedLoopResult` is returned under ``results`` (for
        :func:`softlanding.plotting.plot_closed_loop_states`); not JSON-serializable.
    baseline : bool
        Add the uncontrolled 50 V / 0 V impacts (:func:`uncontrolled_baseline`).

    Returns
    -------
    dict
        ``rows`` (see :func:`closed_loop_row`), ``baseline``, ``settings`` and, if ``keep``,
        ``results``.
    """
    from ..control.sliding_mode import SlidingModeController, simulate_closed_loop
    from ..design.polynomial import quintic_cycle

    act = chapter5_actuator() if actuator is None else actuator
    traj = quintic_cycle(tau_mov, actuator=act)
    ctrl = SlidingModeController(
        u_max, rho1, rho2, nonnegative_current=nonnegative_current, land_after_motion=land_after_motion
    )
    rows = []
    kept = {}
    keep = [float(k) for k in keep]
    t0 = time.perf_counter()
    for T_s in sample_periods:
        T_s = float(T_s)
        sub = 1 if record_interval is None else max(1, int(round(T_s / record_interval)))
        res = simulate_closed_loop(act, traj, ctrl, T_s, rtol=rtol, substeps=sub)
        rows.append(closed_loop_row(res))
        if any(math.isclose(T_s, k, rel_tol=1e-9) for k in keep):
            kept[T_s] = res
    out = {
        "rows": rows,
        "settings": {
            "actuator": getattr(act, "name", ""),
            "z_max": act.z_max,
            "tau_mov": tau_mov,
            "u_max": u_max,
            "rho1": rho1,
            "rho2": rho2,
            "nonnegative_current": nonnegative_current,
            "land_after_motion": land_after_motion,
            "record_interval": record_interval,
            "rtol": rtol,
        },
        "wall_time": time.perf_counter() - t0,
    }
    if baseline:
        out["baseline"] = uncontrolled_baseline(act, u_on=u_max)
    if kept:
        out["results"] = kept
    return out


# ------------------------------------------------------------------------------ Fig. 5.2
def reference_signal_sets(actuator=None, tau_movs: Sequence[float] = (3e-3, 4e-3, 5e-3), n_points: int = 6001) -> dict:
    """Reference signals of Fig. 5.2 (:func:`softlanding.control.sliding_mode.reference_signals`)
    of the quintic cycle of each motion duration [s], on ``n_points`` instants; keyed by τ_mov,
    in the given order, for :func:`softlanding.plotting.plot_reference_signals`."""
    from ..control.sliding_mode import reference_signals
    from ..design.polynomial import quintic_cycle

    act = chapter5_actuator() if actuator is None else actuator
    return {tau: reference_signals(act, quintic_cycle(tau, actuator=act), n_points=n_points) for tau in tau_movs}


def format_sweep_table(sweep: Mapping) -> list[str]:
    """Plain-text table of a sweep (one line per sampling period).

    ``v_c mk`` / ``v_c br`` are the landing velocities on the final stop; when the armature never
    touched it, the column shows the gap left at the end of the operation (``gap 0.152um``).
    ``eq`` columns are (5.42) over every impact inside the operation window.
    """

    def vc(r, kind):
        x = r[f"v_c_{kind}"]
        if x is None:
            return f"gap {r[f'residual_gap_{kind}'] * 1e6:.3g}um"
        return format(x, "+.4f")

    lines = [
        f"{'T_s [µs]':>8} {'v_c mk [m/s]':>13} {'v_c br [m/s]':>13} {'eq mk':>8} {'eq br':>8} "
        f"{'v_c,eq':>8} {'max|z~|/stroke':>14}"
    ]
    for r in sweep["rows"]:
        lines.append(
            f"{r['sample_period'] * 1e6:8g} {vc(r, 'making'):>13} {vc(r, 'breaking'):>13} "
            f"{r['v_c_eq_making']:8.4f} {r['v_c_eq_breaking']:8.4f} {r['v_c_eq']:8.4f} "
            f"{r['max_tracking_error_relative'] * 100:13.3f}%"
        )
    base = sweep.get("baseline")
    if base:
        lines.append(
            f"uncontrolled {base['u_on']:g} V / {base['u_off']:g} V: making {base['making']:+.4f} m/s, "
            f"breaking {base['breaking']:+.4f} m/s (thesis {THESIS_UNCONTROLLED['making']:+.3f}, "
            f"{THESIS_UNCONTROLLED['breaking']:+.3f})"
        )
    return lines
