"""Compiled event-driven Dormand-Prince integrator of the actuator hybrid automata.

Array in, array out, no I/O: the user-facing API is :mod:`softlanding.sim.simulate`, the argument
and result layout and the validated entry are in :mod:`softlanding.sim.layout`. The automaton
(modes, guards, resets, energy terms) is specified in ``docs/automaton.md`` and ``docs/ram-gp.md``;
one integrator covers the three-mode mechanical automaton of Fig. 2.3, the six-mode automaton with a
diode of Fig. 3.2 ((3.44)-(3.45)) and the k_eddy = 0 variant of Fig. B.2, for RAM-FK (2.56)-(2.58),
RAM-JA (2.59)-(2.61), their reduced forms (2.62)-(2.78) and the generalized-Preisach reference model
RAM-GP, with voltage or current input. The model code selects the flow map; the RAM-GP
discrete state (reversal stack of H_e, wiping out) is carried by arguments that the other models
ignore.

Integration uses the Dormand-Prince 5(4) pair with the same coefficients, error norm and step
controller as ``scipy.integrate.RK45``; events are located on the 4th-order dense output by
bracketing and the Illinois variant of regula falsi, to ~1e-15 s. The integration never crosses a
knot of a zero-order-hold or linear input; a smooth linear input (``INTERP_LINEAR_SMOOTH``) is
evaluated at every stage inside a step, and only its breakpoints (:func:`_is_break`) end a step.

Every model equation is the compiled function of :mod:`softlanding.model` ((2.30) reluctance,
(2.37) saturation, (2.19) force, Jiles-Atherton, Preisach); the kernel adds only the automaton.
"""

import math

import numpy as np
from numba import njit, prange

from ..model.forces import magnetic_force, magnetic_force_inline, restitution_coefficient
from ..model.jiles_atherton import ja_core_mmf_rate, ja_reduced_dMc_dlambda
from ..model.preisach import gp_core_mmf_rate, gp_state
from ..model.reluctance import gap_reluctance, gap_reluctance_and_d1_inline
from ..model.saturation import core_mmf_fk_dphi_inline, core_mmf_fk_inline, flux_from_current_fk
from .layout import (
    CORE_PART_WIDTH,
    MAX_CORE_PARTS,
    CP_AC,
    CP_ALPHA,
    CP_B,
    CP_C,
    CP_INV_PHISAT,
    CP_KAPPA,
    CP_LC,
    CP_MSAT,
    CP_RC0,
    INPUT_CURRENT,
    INPUT_VOLTAGE,
    INTERP_LINEAR_SMOOTH,
    INTERP_PREVIOUS,
    MECH_LOWER,
    MIN_SMOOTH_SEGMENT,
    MECH_MOTION,
    MECH_UPPER,
    MODEL_FK,
    MODEL_GP,
    STOP_AT_REST,
    STOP_SETTLED,
    MODEL_JA,
    MODEL_JA_REDUCED,
    N_ENERGY,
    N_INFO,
    N_PARAMS,
    NX,
    P_AC,
    P_ALPHA,
    P_B,
    P_C,
    P_CF,
    P_DRG0,
    P_FC,
    P_GAMMA,
    P_GAMMA_YIELD,
    P_K1,
    P_K2,
    P_KAPPA,
    P_KEDDY,
    P_KSP,
    P_LC,
    P_M,
    P_MSAT,
    P_N,
    P_PHISAT,
    P_R,
    P_RC0,
    P_RG0,
    P_ZMAX,
    P_ZMIN,
    P_ZSP,
    KernelOutput,
    Status,
    INFO_ACCEPTED,
    INFO_DIRECTION,
    INFO_ENERGY,
    INFO_FINAL_MODE,
    INFO_FINAL_STATE,
    INFO_N_CONTACTS,
    INFO_N_STACK,
    INFO_REJECTED,
    INFO_REVERSALS,
    INFO_RHS,
    INFO_WIPE_OUTS,
)

# Fast-math flags that keep IEEE semantics for NaN/inf (the non-finite checks must survive) and
# signed zeros irrelevant to the physics: contraction (FMA), reciprocal and reassociation.
_FM = {"contract", "arcp", "reassoc", "nsz"}

# ----------------------------------------------------------------------------- work vector
# the packed parameters (layout.P_*), then derived values filled in by _prepare (reciprocals and
# logarithms, to save divisions in the right-hand side)
# (offsets from N_PARAMS, so that a new packed parameter cannot be overwritten by them)
P_INV_M, P_INV_DEN, P_LNK2, P_INV_PHISAT, P_INV_KEDDY = (N_PARAMS + j for j in range(5))
# discrete state kept in the work vector: direction δ of magnetization (RAM-JA, RAM-GP), +1 or -1
P_MAG_DIRECTION = N_PARAMS + 5
# RAM-GP branch cache: last reversal point of H_e (the branch reference), wiping-out threshold of
# the branch, 1.0 in the demagnetized state (no reversal in memory)
Q_REF, Q_THR, Q_VIRGIN = N_PARAMS + 6, N_PARAMS + 7, N_PARAMS + 8
# number of core parts beyond the first (RAM-FK, RAM-JA; 0 for a one-part core and the other models)
P_CORE_EXTRA = N_PARAMS + 9
# then the packed Preisach vector (RAM-GP) or the core-parts vector (RAM-FK, RAM-JA: entry 0 the
# number of further parts, then layout.CORE_PART_WIDTH constants per part): carried in the work
# vector, so that the functions of the flow and the guards take one array (every further array
# argument costs each call, measured ~10 % on RAM-JA)
Q_GP = N_PARAMS + 10
#: first constant of the core part beyond the first with index j: Q_PARTS + CORE_PART_WIDTH j + CP_*
Q_PARTS = Q_GP + 1
# number of guard functions: 0 z_min, 1 z_max, 2 stick/slip, 3 diode, 4 magnetization reversal,
# 5 wiping out (RAM-GP)
NG = 6

# state layout: z, v, e1, e2, then energy accumulators, then (RAM-JA with a core of several parts)
# the magnetomotive forces F_ci of the parts beyond the first (e2 is the total core MMF Σ_i F_ci)
I_ETERM, I_ERES, I_EEDDY, I_EDAMP, I_EFRIC, I_ECORE = 4, 5, 6, 7, 8, 9
NY = 10
# most core parts beyond the first (their RAM-JA states): the stage array K has room for them, so that
# its shape is a compile-time constant (with a run-time shape the stage sums of a one-part core
# compiled differently and changed in the last bits, measured)
MAX_HIDDEN = MAX_CORE_PARTS - 1

# status codes (layout.Status)
STATUS_OK = int(Status.OK)
STATUS_STEP_UNDERFLOW = int(Status.STEP_UNDERFLOW)
STATUS_MAX_STEPS = int(Status.MAX_STEPS)
STATUS_NONFINITE = int(Status.NONFINITE)
STATUS_STACK_FULL = int(Status.STACK_FULL)

#: A step of a smooth linear input with an input tolerance straddles a kink (slope change Δs) only
#: while KINK_WEIGHT · h · |Δs| stays within the tolerance, else it ends there: the stages of a step
#: straddling a kink deviate from one smooth input by about h |Δs| / 16, and the embedded error
#: estimate sees a kink in the middle of a step with a weight of only ~0.003 h |Δs|.
KINK_WEIGHT = 1.0 / 16.0

BOUNCE_REST_SPEED = 1e-6  # m/s: a rebound slower than this ends the bouncing (no Zeno)

# Dormand-Prince 5(4) tableau (as scipy.integrate.RK45)
_C2, _C3, _C4, _C5 = 0.2, 0.3, 0.8, 8.0 / 9.0
_A21 = 0.2
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_E1, _E3, _E4, _E5, _E6, _E7 = (
    -71.0 / 57600.0,
    71.0 / 16695.0,
    -71.0 / 1920.0,
    17253.0 / 339200.0,
    -22.0 / 525.0,
    1.0 / 40.0,
)
# the same tableau as arrays; row 6 of _A is the 5th-order solution (FSAL)
_A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [_A21, 0.0, 0.0, 0.0, 0.0, 0.0],
        [_A31, _A32, 0.0, 0.0, 0.0, 0.0],
        [_A41, _A42, _A43, 0.0, 0.0, 0.0],
        [_A51, _A52, _A53, _A54, 0.0, 0.0],
        [_A61, _A62, _A63, _A64, _A65, 0.0],
        [_B1, 0.0, _B3, _B4, _B5, _B6],
    ]
)
_CC = np.array([0.0, _C2, _C3, _C4, _C5, 1.0, 1.0])
_EE = np.array([_E1, 0.0, _E3, _E4, _E5, _E6, _E7])
# dense output (Shampine), rows = stages 1..7, columns = θ, θ², θ³, θ⁴
_P = np.array(
    [
        [1.0, -2.8535800653862835, 3.0717434641059005, -1.1270175653862835],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 4.023133379230305, -6.249321565289, 2.675424484351598],
        [0.0, -3.7324019615885042, 10.068970589843675, -5.685526961588504],
        [0.0, 2.5548038301849423, -6.399112377351017, 3.5219323679207912],
        [0.0, -1.3744241142186024, 3.272657752246729, -1.7672812570757455],
        [0.0, 1.3824689317781436, -3.764937863556287, 2.382468931778144],
    ]
)


# ----------------------------------------------------------------------------- electromagnetics
@njit(cache=True, error_model="numpy", fastmath=_FM)
def _prepare(p, gp, direction, model):
    """Work vector: the packed parameters, the derived values used by the right-hand side, the
    discrete magnetization state (direction ``direction`` = ±1) and the model vector ``gp`` (the
    Preisach vector of RAM-GP, the core-parts vector of RAM-FK and RAM-JA)."""
    q = np.zeros(Q_GP + gp.shape[0])
    for j in range(N_PARAMS):
        q[j] = p[j]
    for j in range(gp.shape[0]):
        q[Q_GP + j] = gp[j]
    if model == MODEL_FK or model == MODEL_JA:
        q[P_CORE_EXTRA] = gp[0]
    q[P_INV_M] = 1.0 / p[P_M]
    q[P_INV_DEN] = 1.0 / (p[P_N] * p[P_N] + p[P_R] * p[P_KEDDY])
    q[P_LNK2] = math.log(p[P_K2])
    q[P_INV_PHISAT] = 1.0 / p[P_PHISAT] if p[P_PHISAT] > 0.0 else 0.0
    q[P_INV_KEDDY] = 1.0 / p[P_KEDDY] if p[P_KEDDY] > 0.0 else 0.0
    q[P_MAG_DIRECTION] = 1.0 if direction >= 0.0 else -1.0
    return q


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def _fk_core_extra(p, e1):
    """RAM-FK core term of the parts beyond the first, Σ_{i>1} F_ci(φ) of (2.11)-(2.12), (2.37), from
    the core-parts vector. The callers add it to part 1's F_c1(φ) only when there are such parts, so
    that the one-part expressions compile as they did (fast-math may factor Rg φ + F_c1(φ); adding a
    zero sum in the same expression changed the last bits, measured)."""
    core = 0.0
    for j in range(int(p[P_CORE_EXTRA])):
        q = Q_PARTS + CORE_PART_WIDTH * j
        core += core_mmf_fk_inline(e1, p[q + CP_RC0], p[q + CP_INV_PHISAT])
    return core


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _ja_parts_rates(p, y, de1, dy):
    """RAM-JA with a core of several parts, (2.52)-(2.54) per part: Ḟ_ci = (dF_ci/dφ) φ̇ for every part.

    The parts share φ (so the direction δ of every part is that of φ̇); part i > 1 has its own state
    F_ci = y[NY + i − 2], part 1 holds the rest of the total e2 = Σ_i F_ci. Writes the parts' rates to
    dy[NY:] and their sum, the rate of e2, to dy[3]."""
    e1 = y[2]
    direction = p[P_MAG_DIRECTION]
    f1 = y[3]
    total = 0.0
    for j in range(int(p[P_CORE_EXTRA])):
        q = Q_PARTS + CORE_PART_WIDTH * j
        fj = y[NY + j]
        f1 -= fj
        r = (
            ja_core_mmf_rate(
                e1,
                fj,
                direction,
                p[q + CP_MSAT],
                p[q + CP_B],
                p[q + CP_C],
                p[q + CP_KAPPA],
                p[q + CP_ALPHA],
                p[q + CP_LC],
                p[q + CP_AC],
            )
            * de1
        )
        dy[NY + j] = r
        total += r
    r1 = ja_core_mmf_rate(e1, f1, direction, p[P_MSAT], p[P_B], p[P_C], p[P_KAPPA], p[P_ALPHA], p[P_LC], p[P_AC])
    dy[3] = r1 * de1 + total


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _theta(model, p, z, e1, e2):
    """Total magnetomotive force Θ of gap and core and the gap derivative R_g'(z)."""
    Rg, dRg = gap_reluctance_and_d1_inline(z, p[P_RG0], p[P_DRG0], p[P_K1], p[P_LNK2])
    if model == MODEL_FK:
        th = Rg * e1 + core_mmf_fk_inline(e1, p[P_RC0], p[P_INV_PHISAT])
        if p[P_CORE_EXTRA] > 0.0:
            th += _fk_core_extra(p, e1)
    elif model == MODEL_JA_REDUCED:
        th = Rg * e1 - e2
    else:
        th = Rg * e1 + e2
    return th, Rg, dRg


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _de2_de1(model, p, e1, e2):
    """Rate of the hysteresis state per unit rate of e1 (0 for RAM-FK).

    The direction δ of (2.41)/(2.47) is the discrete state ``p[P_MAG_DIRECTION]``: it is switched by
    the reversal guard exactly where ė1 changes sign, so the flow is smooth inside every step. RAM-GP
    reads its branch (reference point, demagnetized or not) from the work vector."""
    if model == MODEL_FK:
        return 0.0
    direction = p[P_MAG_DIRECTION]
    if model == MODEL_JA:
        return ja_core_mmf_rate(e1, e2, direction, p[P_MSAT], p[P_B], p[P_C], p[P_KAPPA], p[P_ALPHA], p[P_LC], p[P_AC])
    if model == MODEL_GP:
        return gp_core_mmf_rate(e1, e2, direction, p[Q_REF], p[Q_VIRGIN] > 0.0, p[Q_GP:])
    return ja_reduced_dMc_dlambda(e1, e2, direction, p[P_MSAT], p[P_B], p[P_C], p[P_KAPPA], p[P_ALPHA])


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _algebraic(model, p, input_kind):
    return input_kind == INPUT_CURRENT and p[P_KEDDY] == 0.0


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _electrical(model, p, input_kind, blocked, z, v, e1, e2, u, du):
    """Electrical subsystem: returns (ė1, ė2, i_coil, v_coil, Rg, dRg, e1_effective).

    (2.12)-(2.16), (3.44)-(3.45); ``u`` is the input value and ``du`` its time derivative (used only
    by the algebraic-flux case k_eddy = 0 under current input). Written with a single exit and no
    tuple-returning calls that are not inlined: numba then keeps everything in registers (5x faster
    than the nested version, measured).
    """
    N = p[P_N]
    R = p[P_R]
    k = p[P_KEDDY]
    Rg, dRg = gap_reluctance_and_d1_inline(z, p[P_RG0], p[P_DRG0], p[P_K1], p[P_LNK2])
    de1 = 0.0
    de2 = 0.0
    i = 0.0
    vc = 0.0
    e1_eff = e1
    if input_kind == INPUT_CURRENT and k == 0.0:
        # algebraic flux (RAM-FK): (R_g + R_c(φ)) φ = N ι, and its implicit time derivative
        phi = flux_from_current_fk(u, N, Rg, p[P_RC0], p[P_PHISAT])
        dphi = (N * du - dRg * v * phi) / (Rg + core_mmf_fk_dphi_inline(phi, p[P_RC0], p[P_INV_PHISAT]))
        i = u
        vc = R * u + N * dphi
        e1_eff = phi
    else:
        if model == MODEL_FK:
            th = Rg * e1 + core_mmf_fk_inline(e1, p[P_RC0], p[P_INV_PHISAT])
            if p[P_CORE_EXTRA] > 0.0:
                th += _fk_core_extra(p, e1)
        elif model == MODEL_JA_REDUCED:
            th = Rg * e1 - e2
        else:
            th = Rg * e1 + e2
        if input_kind == INPUT_CURRENT:
            i = u
            de1 = (N * i - th) * p[P_INV_KEDDY]
            vc = R * i + N * de1
        elif blocked:
            if k > 0.0:
                de1 = -th * p[P_INV_KEDDY]
                vc = N * de1
        else:
            inv_den = p[P_INV_DEN]
            de1 = (N * u - R * th) * inv_den
            i = (N * th + k * u) * inv_den
            vc = u
        if model != MODEL_FK and p[P_CORE_EXTRA] == 0.0:
            # (a core of several parts: the parts' rates are those of _ja_parts_rates, in _rhs)
            de2 = _de2_de1(model, p, e1, e2) * de1
    return de1, de2, i, vc, Rg, dRg, e1_eff


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def _rhs_fk(p, input_kind, mech, blocked, stuck, fixed, t, y, u0, slope, t0, dy):
    """RAM-FK flow map (2.13)/(2.12), (2.24), (2.30), (2.37) as straight-line code.

    Same equations as :func:`_rhs` (the tests compare both); kept free of calls into the
    hysteresis code, which makes it several times faster once compiled (measured ~30 ns against
    ~150 ns per evaluation for the generic path). Not used for the algebraic-flux case."""
    z = y[0]
    v = y[1]
    e1 = y[2]
    u = u0 + slope * (t - t0)
    Rg, dRg = gap_reluctance_and_d1_inline(z, p[P_RG0], p[P_DRG0], p[P_K1], p[P_LNK2])
    core = core_mmf_fk_inline(e1, p[P_RC0], p[P_INV_PHISAT])
    th = Rg * e1 + core
    N = p[P_N]
    R = p[P_R]
    k = p[P_KEDDY]
    if input_kind == INPUT_CURRENT:
        i = u
        de1 = (N * i - th) * p[P_INV_KEDDY]
        vc = R * i + N * de1
    elif blocked:
        i = 0.0
        de1 = -th * p[P_INV_KEDDY]
        vc = N * de1
    else:
        de1 = (N * u - R * th) * p[P_INV_DEN]
        i = (N * th + k * u) * p[P_INV_DEN]
        vc = u
    dy[2] = de1
    dy[3] = 0.0
    if mech == MECH_MOTION and not stuck and not fixed:
        fmag = magnetic_force_inline(dRg, e1)
        fsp = p[P_KSP] * (p[P_ZSP] - z)
        fc = p[P_FC]
        if v > 0.0:
            ffric = -fc
        elif v < 0.0:
            ffric = fc
        else:
            ffric = -fc if fsp + fmag > 0.0 else fc
        dy[0] = v
        dy[1] = (fsp - p[P_CF] * v + ffric + fmag) * p[P_INV_M]
        dy[I_EDAMP] = p[P_CF] * v * v
        dy[I_EFRIC] = fc * abs(v)
    else:
        dy[0] = 0.0
        dy[1] = 0.0
        dy[I_EDAMP] = 0.0
        dy[I_EFRIC] = 0.0
    dy[I_ETERM] = vc * i
    dy[I_ERES] = R * i * i
    dy[I_EEDDY] = k * de1 * de1
    dy[I_ECORE] = core * de1


@njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def _flow(model, p, input_kind, mech, blocked, stuck, fixed, t, y, u0, slope, t0, dy):
    """Dispatch to the straight-line RAM-FK flow or the generic one."""
    if model == MODEL_FK and p[P_KEDDY] > 0.0 and p[P_CORE_EXTRA] == 0.0:
        _rhs_fk(p, input_kind, mech, blocked, stuck, fixed, t, y, u0, slope, t0, dy)
    else:
        _rhs(model, p, input_kind, mech, blocked, stuck, fixed, t, y, u0, slope, t0, dy)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _rhs(model, p, input_kind, mech, blocked, stuck, fixed, t, y, u0, slope, t0, dy):
    """Flow map of the current mode with the energy accumulators (docs/automaton.md), written to dy."""
    z = y[0]
    v = y[1]
    u = u0 + slope * (t - t0)
    de1, de2, i, vc, Rg, dRg, e1 = _electrical(model, p, input_kind, blocked, z, v, y[2], y[3], u, slope)
    dy[2] = de1
    dy[3] = de2
    if model == MODEL_JA and p[P_CORE_EXTRA] > 0.0:
        _ja_parts_rates(p, y, de1, dy)
    if mech == MECH_MOTION and not stuck and not fixed:
        fmag = magnetic_force(dRg, e1)
        fsp = p[P_KSP] * (p[P_ZSP] - z)
        fdamp = -p[P_CF] * v
        if v > 0.0:
            ffric = -p[P_FC]
        elif v < 0.0:
            ffric = p[P_FC]
        else:
            ffric = -p[P_FC] if fsp + fmag > 0.0 else p[P_FC]
        dy[0] = v
        dy[1] = (fsp + fdamp + ffric + fmag) * p[P_INV_M]
        dy[I_EDAMP] = p[P_CF] * v * v
        dy[I_EFRIC] = p[P_FC] * abs(v)
    else:
        dy[0] = 0.0
        dy[1] = 0.0
        dy[I_EDAMP] = 0.0
        dy[I_EFRIC] = 0.0
    dy[I_ETERM] = vc * i
    dy[I_ERES] = p[P_R] * i * i
    dy[I_EEDDY] = p[P_KEDDY] * de1 * de1
    if model == MODEL_FK:
        dy[I_ECORE] = core_mmf_fk_inline(e1, p[P_RC0], p[P_INV_PHISAT]) * de1
        if p[P_CORE_EXTRA] > 0.0:
            dy[I_ECORE] += _fk_core_extra(p, e1) * de1
    elif model == MODEL_JA_REDUCED:
        dy[I_ECORE] = -y[3] * de1
    else:
        dy[I_ECORE] = y[3] * de1


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _net_rest_force(model, p, input_kind, z, e1, e2, u):
    """Spring + magnetic force on the armature at rest (v = 0)."""
    if _algebraic(model, p, input_kind):
        Rg = gap_reluctance(z, p[P_RG0], p[P_DRG0], p[P_K1], p[P_K2])
        e1 = flux_from_current_fk(u, p[P_N], Rg, p[P_RC0], p[P_PHISAT])
    Rg, dRg = gap_reluctance_and_d1_inline(z, p[P_RG0], p[P_DRG0], p[P_K1], p[P_LNK2])
    return p[P_KSP] * (p[P_ZSP] - z) + magnetic_force(dRg, e1)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _diode_metric(model, p, input_kind, blocked, z, e1, e2, u):
    """Conducting: the coil current (blocked when it falls through 0). Blocked: the would-be current
    numerator N Θ + k_eddy u (conducts again when it rises through 0). k_eddy = 0 (Fig. B.2): the
    flux while conducting, the input voltage while blocked."""
    k = p[P_KEDDY]
    if k == 0.0:
        return u if blocked else e1
    th, Rg, dRg = _theta(model, p, z, e1, e2)
    return p[P_N] * th + k * u


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _reversal_guard(model, p, input_kind, blocked, z, v, e1, e2, u, slope):
    """ė1 δ: falls through 0 when the magnetization reverses (RAM-JA, RAM-GP). A separate function so
    that the hysteresis code stays out of the guards of RAM-FK (it slows them down when inlined)."""
    de1, de2, i, vc, Rg, dRg, e1_ = _electrical(model, p, input_kind, blocked, z, v, e1, e2, u, slope)
    return de1 * p[P_MAG_DIRECTION]


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _wiping_guard(p, y):
    """RAM-GP: H_e minus the wiping-out threshold of the branch, signed to fall through 0 when H_e
    passes the previous extremum of the same kind (+1 while demagnetized: nothing to wipe out)."""
    if p[Q_VIRGIN] != 0.0:
        return 1.0
    H, M, He = gp_state(y[2], y[3], p[Q_GP:])
    if p[P_MAG_DIRECTION] > 0.0:
        return p[Q_THR] - He
    return He - p[Q_THR]


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _guards(model, p, input_kind, mech, blocked, stuck, fixed, diode, vsign, t, y, u0, slope, t0, g):
    """Guard functions of the current mode, each arranged so that the transition fires when the
    value goes from >= 0 to < 0 (docs/automaton.md). Inactive guards are +1."""
    for j in range(NG):
        g[j] = 1.0
    u = u0 + slope * (t - t0)
    z = y[0]
    v = y[1]
    if not fixed:
        if mech == MECH_MOTION:
            if stuck:
                f = _net_rest_force(model, p, input_kind, z, y[2], y[3], u)
                g[2] = p[P_FC] - abs(f)
            else:
                g[0] = z - p[P_ZMIN]
                g[1] = p[P_ZMAX] - z
                if p[P_FC] > 0.0:
                    g[2] = v * vsign
        elif mech == MECH_LOWER:
            g[0] = -(_net_rest_force(model, p, input_kind, p[P_ZMIN], y[2], y[3], u) - p[P_FC])
        else:
            g[0] = -(-_net_rest_force(model, p, input_kind, p[P_ZMAX], y[2], y[3], u) - p[P_FC])
    if diode and input_kind == INPUT_VOLTAGE:
        m = _diode_metric(model, p, input_kind, blocked, z, y[2], y[3], u)
        g[3] = -m if blocked else m
    if model != MODEL_FK:
        g[4] = _reversal_guard(model, p, input_kind, blocked, z, v, y[2], y[3], u, slope)
        if model == MODEL_GP:
            g[5] = _wiping_guard(p, y)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _dense(yold, K, h, theta, out):
    """Dense output y(t_old + θ h) of the Dormand-Prince step (scipy's RkDenseOutput)."""
    t2 = theta * theta
    t3 = t2 * theta
    t4 = t3 * theta
    for n in range(NX):
        acc = 0.0
        for s in range(7):
            ks = K[s, n]
            if ks != 0.0:
                acc += ks * (_P[s, 0] * theta + _P[s, 1] * t2 + _P[s, 2] * t3 + _P[s, 3] * t4)
        out[n] = yold[n] + h * acc
    for n in range(NX, NY):
        acc = 0.0
        for s in range(7):
            acc += K[s, n] * (_P[s, 0] * theta + _P[s, 1] * t2 + _P[s, 2] * t3 + _P[s, 3] * t4)
        out[n] = yold[n] + h * acc
    for n in range(NY, out.shape[0]):  # the core parts' MMFs (RAM-JA, a core of several parts)
        acc = 0.0
        for s in range(7):
            acc += K[s, n] * (_P[s, 0] * theta + _P[s, 1] * t2 + _P[s, 2] * t3 + _P[s, 3] * t4)
        out[n] = yold[n] + h * acc


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _norm(e, sc):
    acc = 0.0
    for n in range(NX):
        r = e[n] / sc[n]
        acc += r * r
    return math.sqrt(acc / NX)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _input_at(times, values, interp, t, k):
    """Segment (u0, slope, t0) of the input on [times[k], times[k+1])."""
    n = times.shape[0]
    if interp == INTERP_PREVIOUS or k >= n - 1 or k < 0:
        if k < 0:
            return values[0], 0.0, t
        return values[min(k, n - 1)], 0.0, times[min(k, n - 1)]
    dt = times[k + 1] - times[k]
    slope = (values[k + 1] - values[k]) / dt if dt > 0.0 else 0.0
    return values[k], slope, times[k]


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _is_break(times, interp, k):
    """Does knot ``k`` end a step? Every knot of a zero-order-hold or linear input; of a smooth linear
    input (``INTERP_LINEAR_SMOOTH``) the first and the last knot and both ends of every segment
    shorter than ``MIN_SMOOTH_SEGMENT`` (a jump written as a steep ramp, which stages could straddle)."""
    n = times.shape[0]
    if interp != INTERP_LINEAR_SMOOTH or k <= 0 or k >= n - 1:
        return True
    return times[k] - times[k - 1] < MIN_SMOOTH_SEGMENT or times[k + 1] - times[k] < MIN_SMOOTH_SEGMENT


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _next_break(times, interp, k):
    """Index of the first knot after ``k`` that ends a step (``times.shape[0]``: none)."""
    n = times.shape[0]
    j = k + 1
    while j < n and not _is_break(times, interp, j):
        j += 1
    return j


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _input_in_step(times, values, interp, ts, k, kb, u0, slope, t0):
    """Segment (u0, slope, t0) of the input at time ``ts`` of a step that starts in segment ``k`` and
    ends at or before knot ``kb``: the given segment unless the input is smooth linear, then the
    segment that contains ``ts`` (left-continuous at its knots)."""
    if interp != INTERP_LINEAR_SMOOTH:
        return u0, slope, t0
    j = k
    while j + 1 < kb and times[j + 1] < ts:
        j += 1
    if j == k:
        return u0, slope, t0
    return _input_at(times, values, interp, ts, j)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _kink(times, values, j):
    """|Δs|: change of slope of the linear interpolant at the interior knot ``j``."""
    s_left = (values[j] - values[j - 1]) / (times[j] - times[j - 1])
    s_right = (values[j + 1] - values[j]) / (times[j + 1] - times[j])
    return abs(s_right - s_left)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _settled(model, p, input_kind, fixed, diode, mech, y, u):
    """Does the armature, at rest on a stop under the constant input ``u``, stay there for all later
    time? RAM-FK only (False otherwise).

    At a fixed gap and a constant input the RAM-FK flux obeys a scalar autonomous equation in each
    diode mode ((2.13) conducting, the eddy-current decay while blocked), so it moves monotonically
    from its present value to its limit φ∞ (coil current u/R, or the input current; 0 when the diode
    blocks a non-positive voltage), and (2.19) depends on φ². The rest holds for all time if it
    holds, with a margin, at φ, at φ∞ and, when they differ in sign, at φ = 0."""
    if model != MODEL_FK or fixed or mech == MECH_MOTION or p[P_CORE_EXTRA] > 0.0:
        return False
    z = y[0]
    phi = y[2]
    Rg = gap_reluctance(z, p[P_RG0], p[P_DRG0], p[P_K1], p[P_K2])
    if input_kind == INPUT_CURRENT:
        phi_inf = flux_from_current_fk(u, p[P_N], Rg, p[P_RC0], p[P_PHISAT])
    elif diode and u <= 0.0:
        phi_inf = 0.0
        if phi < 0.0:
            return False
    else:
        phi_inf = flux_from_current_fk(u / p[P_R], p[P_N], Rg, p[P_RC0], p[P_PHISAT])
    sign = 1.0 if mech == MECH_LOWER else -1.0  # the net force that would lift the armature off
    fc = p[P_FC]
    for j in range(3):
        f = phi if j == 0 else (phi_inf if j == 1 else 0.0)
        if j == 2 and phi * phi_inf > 0.0:
            break
        # (the flux is given: no algebraic flux from the input current)
        lift = sign * _net_rest_force(MODEL_FK, p, INPUT_VOLTAGE, z, f, 0.0, u) - fc
        if not (lift < -1e-9 * (abs(p[P_KSP] * (p[P_ZSP] - z)) + fc)):
            return False
    return True


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _pass_smooth_knots(times, values, interp, t, k, kb, u0, slope, t0):
    """Move the segment index ``k`` over the smooth knots before ``kb`` that time ``t`` has reached
    (the discrete state need not be re-evaluated there: the input is continuous). Returns
    (k, u0, slope, t0)."""
    j = k
    while j + 1 < kb and times[j + 1] <= t:
        j += 1
    if j == k:
        return k, u0, slope, t0
    a, b, c = _input_at(times, values, interp, t, j)
    return j, a, b, c


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _set_branch(p, stack, n):
    """RAM-GP: cache the branch reference and wiping-out threshold of the stack top in ``p``."""
    if n == 0:
        p[Q_VIRGIN] = 1.0
        p[Q_REF] = 0.0
        p[Q_THR] = math.inf if p[P_MAG_DIRECTION] > 0.0 else -math.inf
    else:
        p[Q_VIRGIN] = 0.0
        p[Q_REF] = stack[n - 1]
        p[Q_THR] = stack[n - 2] if n >= 2 else -stack[0]


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _reverse(p, y, stack, n):
    """RAM-GP reset of the reversal guard: push H_e (not at the demagnetized origin) and flip δ.
    Returns the new stack size, or -1 if the stack is full."""
    H, M, He = gp_state(y[2], y[3], p[Q_GP:])
    if not (n == 0 and He == 0.0):
        if n >= stack.shape[0]:
            return -1
        stack[n] = He
        n += 1
    p[P_MAG_DIRECTION] = -p[P_MAG_DIRECTION]
    _set_branch(p, stack, n)
    return n


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _wipe(p, stack, n):
    """RAM-GP reset of the wiping-out guard: forget the innermost minor loop."""
    n = n - 2 if n >= 2 else 0
    _set_branch(p, stack, n)
    return n


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _pick_modes(model, p, input_kind, fixed, diode, y, u, mech_in, blocked_in, stuck_in, stack, n_stack):
    """Discrete state at the start of a segment (start of simulation or an input knot): direction of
    magnetization (RAM-GP: pushing the reversal point), diode and mechanical modes.

    Returns (mech, blocked, stuck, n_stack); n_stack = -1 when the RAM-GP stack is full."""
    if model != MODEL_FK:
        de1, de2, i, vc, Rg, dRg, e1 = _electrical(model, p, input_kind, blocked_in, y[0], y[1], y[2], y[3], u, 0.0)
        if de1 * p[P_MAG_DIRECTION] < 0.0:
            if model == MODEL_GP:
                n_stack = _reverse(p, y, stack, n_stack)
                if n_stack < 0:
                    return mech_in, blocked_in, stuck_in, n_stack
            else:
                p[P_MAG_DIRECTION] = -p[P_MAG_DIRECTION]
    mech = mech_in
    blocked = blocked_in
    stuck = stuck_in
    if diode and input_kind == INPUT_VOLTAGE:
        m = _diode_metric(model, p, input_kind, blocked, y[0], y[2], y[3], u)
        if blocked:
            if m > 0.0:
                blocked = False
        else:
            if m < 0.0 or (p[P_KEDDY] == 0.0 and m <= 0.0 and u < 0.0):
                blocked = True
                if p[P_KEDDY] == 0.0:
                    y[2] = 0.0
    if fixed:
        return mech, blocked, stuck, n_stack
    fc = p[P_FC]
    if mech == MECH_LOWER:
        if _net_rest_force(model, p, input_kind, p[P_ZMIN], y[2], y[3], u) - fc > 0.0:
            mech = MECH_MOTION
    elif mech == MECH_UPPER:
        if -_net_rest_force(model, p, input_kind, p[P_ZMAX], y[2], y[3], u) - fc > 0.0:
            mech = MECH_MOTION
    elif stuck:
        if abs(_net_rest_force(model, p, input_kind, y[0], y[2], y[3], u)) > fc:
            stuck = False
    return mech, blocked, stuck, n_stack


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _locate(
    model,
    p,
    input_kind,
    mech,
    blocked,
    stuck,
    fixed,
    diode,
    vsign,
    t_old,
    yold,
    K,
    h,
    u0,
    slope,
    t0,
    gold,
    gnew,
    which,
    ytmp,
    gtmp,
    times,
    values,
    interp,
    k,
    kb,
):
    """Earliest guard root in (t_old, t_old + h]; returns θ ∈ (0, 1] and the guard index (-1: none).

    A guard that starts at exactly 0 (just after a reset at a stop) or ends non-negative is
    bracketed by sampling the dense output, so a quick return to the same stop within one step is
    not missed. The root is refined with the Illinois variant of regula falsi to ~1e-15 s."""
    best_theta = 2.0
    best_j = -1
    nsamp = 8
    for j in range(NG):
        if not which[j]:
            continue
        a = 0.0
        ga = gold[j]
        b = 1.0
        gb = gnew[j]
        if ga <= 0.0 or gb >= 0.0:
            found = False
            a = 0.0
            ga = max(gold[j], 0.0)
            for s in range(1, nsamp + 1):
                th = s / nsamp
                _dense(yold, K, h, th, ytmp)
                us, dus, tus = _input_in_step(times, values, interp, t_old + th * h, k, kb, u0, slope, t0)
                _guards(
                    model,
                    p,
                    input_kind,
                    mech,
                    blocked,
                    stuck,
                    fixed,
                    diode,
                    vsign,
                    t_old + th * h,
                    ytmp,
                    us,
                    dus,
                    tus,
                    gtmp,
                )
                if gtmp[j] < 0.0:
                    b = th
                    gb = gtmp[j]
                    found = True
                    break
                a = th
                ga = gtmp[j]
            if not found:
                continue
        side = 0
        for it in range(200):
            if (b - a) * h <= 1e-15 + 4e-16 * abs(t_old):
                break
            c = (a * gb - b * ga) / (gb - ga)
            if not (c > a and c < b):
                c = 0.5 * (a + b)
            _dense(yold, K, h, c, ytmp)
            us, dus, tus = _input_in_step(times, values, interp, t_old + c * h, k, kb, u0, slope, t0)
            _guards(
                model, p, input_kind, mech, blocked, stuck, fixed, diode, vsign, t_old + c * h, ytmp, us, dus, tus, gtmp
            )
            gc = gtmp[j]
            if gc < 0.0:
                b = c
                gb = gc
                if side == -1:
                    ga *= 0.5
                side = -1
            else:
                a = c
                ga = gc
                if side == 1:
                    gb *= 0.5
                side = 1
        if b < best_theta:
            best_theta = b
            best_j = j
    return best_theta, best_j


@njit(cache=True, error_model="numpy", fastmath=_FM)
def integrate(
    model,
    input_kind,
    p,
    gp,
    times,
    values,
    interp,
    t_start,
    t_end,
    y0,
    mech0,
    blocked0,
    fixed,
    diode,
    stop_at_rest,
    rtol,
    atol,
    h_max,
    max_steps,
    record,
    cap,
    stack0,
    n_stack0,
    direction0,
):
    """Integrate the hybrid automaton from ``t_start`` to ``t_end``.

    The arguments are those of :class:`softlanding.sim.layout.KernelInput`, in its order (build
    them with :func:`softlanding.sim.layout.kernel_input`).

    Parameters
    ----------
    model : int
        MODEL_FK, MODEL_JA, MODEL_JA_REDUCED or MODEL_GP (the reduced RAM-FK is MODEL_FK with N = 1).
    input_kind : int
        INPUT_VOLTAGE or INPUT_CURRENT.
    p : float64[N_PARAMS]
        Packed parameters (see the ``layout.P_*`` indices).
    gp : float64[:]
        Model vector: the packed Preisach vector (RAM-GP), or the core-parts vector of RAM-FK and
        RAM-JA (layout.CORE_PART_WIDTH: the parts of a core beyond the first, (2.11); zeros for a
        one-part core).
    times, values : float64[:]
        Input knots (increasing) and values; ``interp`` INTERP_PREVIOUS, INTERP_LINEAR or
        INTERP_LINEAR_SMOOTH.
    y0 : float64[4] or float64[4 + n]
        Initial z [m], v [m/s], e1, e2; RAM-JA with n core parts beyond the first may append their
        MMFs F_ci [A] (default 0). The final state has the same layout.
    mech0 : int
        Initial mechanical mode (1, 2, 3); ``blocked0`` initial diode state.
    fixed, diode : bool
        Freeze the mechanics; enable the diode modes 4-6.
    stop_at_rest : int
        ``STOP_AT_REST`` (or True): end the simulation as soon as the armature comes to rest on a stop
        after a landing (one commutation), instead of at ``t_end``. ``STOP_SETTLED``: end it once the
        armature rests on a stop past the input's last knot and :func:`_settled` shows that it stays
        there until ``t_end`` (the contacts and final position are those of the run to ``t_end``; the
        energies and the flux are those of the stopping time). ``STOP_NEVER`` (False): run to t_end.
    rtol : float, atol : float64[4]
        Tolerances, as in scipy's RK45.
    h_max : float
        Largest step [s].
    max_steps : int
        Step budget (accepted + rejected).
    record : bool
        Store the trajectory (every accepted step and every event); else only the final state.
    cap : int
        Initial capacity of the trajectory arrays.
    stack0, n_stack0, direction0
        RAM-GP reversal memory: points ``stack0[:n_stack0]`` of H_e [A/m] (capacity
        ``stack0.shape[0]``; not modified) and the direction of magnetization (±1.0). Ignored by the
        other models (pass an empty stack, 0 and 1.0).

    Returns
    -------
    KernelOutput
        Named results (:class:`softlanding.sim.layout.KernelOutput`).
    """
    p = _prepare(p, gp, direction0, model)
    # RAM-JA with a core of several parts: the MMFs of the parts beyond the first, after the energies
    n_hidden = int(p[P_CORE_EXTRA]) if model == MODEL_JA else 0
    ny = NY + n_hidden
    if model == MODEL_GP:
        stack = stack0.copy()
        n_stack = n_stack0
        _set_branch(p, stack, n_stack)
    else:
        stack = stack0
        n_stack = 0
    n_rev = 0
    n_wipe = 0
    y = np.zeros(ny)
    for n in range(NX):
        y[n] = y0[n]
    for j in range(min(n_hidden, y0.shape[0] - NX)):
        y[NY + j] = y0[NX + j]
    ynew = np.zeros(ny)
    yerr = np.zeros(ny)
    ytmp = np.zeros(ny)
    K = np.zeros((7, NY + MAX_HIDDEN))
    g_old = np.zeros(NG)
    g_new = np.zeros(NG)
    gtmp = np.zeros(NG)
    which = np.zeros(NG, dtype=np.bool_)
    sc = np.zeros(NX)

    if record:
        t_out = np.empty(cap)
        Y_out = np.empty((cap, NX))
        m_out = np.empty(cap, dtype=np.int64)
        i_out = np.empty(cap)
        v_out = np.empty(cap)
    else:
        t_out = np.empty(1)
        Y_out = np.empty((1, NX))
        m_out = np.empty(1, dtype=np.int64)
        i_out = np.empty(1)
        v_out = np.empty(1)
    n_out = 0
    ccap = 16
    contacts = np.empty((ccap, 4))
    n_contacts = 0
    impact_energy = 0.0
    bounce_counter = 0

    mech = mech0
    blocked = blocked0
    stuck = False
    t = t_start
    n_knots = times.shape[0]
    status = STATUS_OK
    # segment index k: times[k] <= t < times[k+1]  (k = -1 before the first knot)
    k = -1
    while k + 1 < n_knots and times[k + 1] <= t:
        k += 1
    u0, slope, tu0 = _input_at(times, values, interp, t, k)
    # the next knot that ends a step (every knot unless the input is smooth linear)
    kb = _next_break(times, interp, k)
    smooth = interp == INTERP_LINEAR_SMOOTH
    # a smooth input with a fifth absolute tolerance atol[4] (the input's unit): the error estimate
    # includes that of the input as a shadow state u' = du/dt, whose embedded error h Σ e_j u'(t_j)
    # vanishes on a linear piece and measures the kinks a step straddles
    input_control = smooth and atol.shape[0] > NX
    atol_u = atol[NX] if input_control else 0.0
    # the input is constant from segment k_const on (the settled stop)
    k_const = n_knots - 1
    while k_const > 0 and values[k_const - 1] == values[n_knots - 1]:
        k_const -= 1
    mech, blocked, stuck, n_stack = _pick_modes(
        model, p, input_kind, fixed, diode, y, u0 + slope * (t - tu0), mech, blocked, stuck, stack, n_stack
    )
    if n_stack < 0:
        status = STATUS_STACK_FULL
        n_stack = stack.shape[0]
    if _algebraic(model, p, input_kind):
        Rg = gap_reluctance(y[0], p[P_RG0], p[P_DRG0], p[P_K1], p[P_K2])
        y[2] = flux_from_current_fk(u0 + slope * (t - tu0), p[P_N], Rg, p[P_RC0], p[P_PHISAT])
    stop_now = (
        stop_at_rest == STOP_SETTLED
        and k >= k_const
        and k >= 0
        and _settled(model, p, input_kind, fixed, diode, mech, y, u0 + slope * (t - tu0))
    )

    n_acc = 0
    n_rej = 0
    n_rhs = 0
    h = -1.0
    h_next = -1.0
    need_k1 = True
    tiny = 1e-13
    do_record = record
    g_valid = False
    while status == STATUS_OK:
        # ---- record the current point
        if do_record:
            if n_out >= t_out.shape[0]:
                newcap = 2 * t_out.shape[0]
                t2 = np.empty(newcap)
                Y2 = np.empty((newcap, NX))
                m2 = np.empty(newcap, dtype=np.int64)
                i2 = np.empty(newcap)
                v2 = np.empty(newcap)
                t2[:n_out] = t_out[:n_out]
                Y2[:n_out] = Y_out[:n_out]
                m2[:n_out] = m_out[:n_out]
                i2[:n_out] = i_out[:n_out]
                v2[:n_out] = v_out[:n_out]
                t_out, Y_out, m_out, i_out, v_out = t2, Y2, m2, i2, v2
            t_out[n_out] = t
            for n in range(NX):
                Y_out[n_out, n] = y[n]
            m_out[n_out] = mech + (3 if blocked else 0)
            uu = u0 + slope * (t - tu0)
            de1, de2, ii, vc, Rg_, dRg_, e1_ = _electrical(
                model, p, input_kind, blocked, y[0], y[1], y[2], y[3], uu, slope
            )
            i_out[n_out] = ii
            v_out[n_out] = vc
            n_out += 1
        do_record = record
        if t >= t_end - tiny or stop_now:
            break
        # ---- input knots reached: new segment, re-evaluate the discrete state
        if k + 1 < n_knots and times[k + 1] <= t + tiny:
            while k + 1 < n_knots and times[k + 1] <= t + tiny:
                k += 1
            u0, slope, tu0 = _input_at(times, values, interp, t, k)
            kb = _next_break(times, interp, k)
            direction_before = p[P_MAG_DIRECTION]
            mech, blocked, stuck, n_stack = _pick_modes(
                model, p, input_kind, fixed, diode, y, u0 + slope * (t - tu0), mech, blocked, stuck, stack, n_stack
            )
            if p[P_MAG_DIRECTION] != direction_before:
                n_rev += 1
            if n_stack < 0:
                status = STATUS_STACK_FULL
                n_stack = stack.shape[0]
                break
            if _algebraic(model, p, input_kind):
                Rg = gap_reluctance(y[0], p[P_RG0], p[P_DRG0], p[P_K1], p[P_K2])
                y[2] = flux_from_current_fk(u0 + slope * (t - tu0), p[P_N], Rg, p[P_RC0], p[P_PHISAT])
            need_k1 = True
            g_valid = False
            if (
                stop_at_rest == STOP_SETTLED
                and k >= k_const
                and _settled(model, p, input_kind, fixed, diode, mech, y, u0 + slope * (t - tu0))
            ):
                stop_now = True
            continue  # record the post-knot point
        t_stop = t_end
        if kb < n_knots and times[kb] < t_stop:
            t_stop = times[kb]
        if need_k1:
            _flow(model, p, input_kind, mech, blocked, stuck, fixed, t, y, u0, slope, tu0, K[0])
            n_rhs += 1
            need_k1 = False
        if h <= 0.0:
            # initial step (Hairer, Norsett & Wanner II.4, as scipy)
            for n in range(NX):
                sc[n] = atol[n] + rtol * abs(y[n])
            d0 = _norm(y, sc)
            d1 = _norm(K[0], sc)
            h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
            h0 = min(h0, t_stop - t)
            for n in range(NY):
                ytmp[n] = y[n] + h0 * K[0, n]
            for n in range(NY, ny):
                ytmp[n] = y[n] + h0 * K[0, n]
            us, dus, tus = _input_in_step(times, values, interp, t + h0, k, kb, u0, slope, tu0)
            _flow(model, p, input_kind, mech, blocked, stuck, fixed, t + h0, ytmp, us, dus, tus, K[1])
            n_rhs += 1
            for n in range(NX):
                yerr[n] = K[1, n] - K[0, n]
            d2 = _norm(yerr, sc) / h0
            if d1 <= 1e-15 and d2 <= 1e-15:
                h1 = max(1e-6, h0 * 1e-3)
            else:
                h1 = (0.01 / max(d1, d2)) ** 0.2
            h = min(100.0 * h0, h1, h_max)
        if input_control:
            # end the step at the first kink it would straddle beyond the input tolerance
            j = k + 1
            while j < kb and times[j] < t + h and times[j] < t_stop:
                if KINK_WEIGHT * h * _kink(times, values, j) > atol_u:
                    t_stop = times[j]
                    break
                j += 1
        # ---- one accepted step
        hit_stop = False
        while True:
            if n_acc + n_rej >= max_steps:
                status = STATUS_MAX_STEPS
                break
            if h >= t_stop - t:
                h = t_stop - t
                hit_stop = True
            else:
                hit_stop = False
            if h < 1e-15 * max(1e-3, abs(t)) and not hit_stop:
                status = STATUS_STEP_UNDERFLOW
                break
            err_u = _EE[0] * slope
            # the stage times do not decrease: each stage's segment is searched from the previous one's
            ks = k
            us = u0
            dus = slope
            tus = tu0
            for st in range(1, 7):
                # (the states of the one-part core in a loop of fixed length, then the core parts')
                for n in range(NY):
                    acc = 0.0
                    for j in range(st):
                        acc += _A[st, j] * K[j, n]
                    ytmp[n] = y[n] + h * acc
                for n in range(NY, ny):
                    acc = 0.0
                    for j in range(st):
                        acc += _A[st, j] * K[j, n]
                    ytmp[n] = y[n] + h * acc
                if st == 6:
                    for n in range(ny):
                        ynew[n] = ytmp[n]
                ts = t + _CC[st] * h
                if smooth:
                    j = ks
                    while j + 1 < kb and times[j + 1] < ts:
                        j += 1
                    if j != ks:
                        ks = j
                        us, dus, tus = _input_at(times, values, interp, ts, j)
                err_u += _EE[st] * dus
                _flow(model, p, input_kind, mech, blocked, stuck, fixed, ts, ytmp, us, dus, tus, K[st])
            n_rhs += 6
            for n in range(NX):
                acc = 0.0
                for j in range(7):
                    acc += _EE[j] * K[j, n]
                yerr[n] = h * acc
                sc[n] = atol[n] + rtol * max(abs(y[n]), abs(ynew[n]))
            err = _norm(yerr, sc)
            if n_hidden > 0:
                # the parts' MMFs are states of the error control too, with the tolerance of e2
                acc2 = err * err * NX
                for jh in range(n_hidden):
                    n = NY + jh
                    acc = 0.0
                    for j in range(7):
                        acc += _EE[j] * K[j, n]
                    r = h * acc / (atol[3] + rtol * max(abs(y[n]), abs(ynew[n])))
                    acc2 += r * r
                err = math.sqrt(acc2 / (NX + n_hidden))
            if input_control:
                r_u = h * err_u / (atol_u + rtol * abs(u0 + slope * (t - tu0)))
                err = math.sqrt((err * err * NX + r_u * r_u) / (NX + 1))
            if not (err == err):  # NaN: reject hard
                err = 1e10
            if err <= 1.0:
                n_acc += 1
                fac = 10.0 if err == 0.0 else min(10.0, 0.9 * err**-0.2)
                h_next = min(h * fac, h_max)
                if hit_stop and h_next < h:
                    h_next = h
                break
            n_rej += 1
            h = h * max(0.2, 0.9 * err**-0.2)
        if status != STATUS_OK:
            break
        for n in range(ny):
            if not math.isfinite(ynew[n]):
                status = STATUS_NONFINITE
        if status != STATUS_OK:
            break
        # ---- guards
        vsign = 1.0
        if y[1] < 0.0:
            vsign = -1.0
        elif y[1] == 0.0 and K[0, 1] < 0.0:
            vsign = -1.0
        if not g_valid:
            _guards(model, p, input_kind, mech, blocked, stuck, fixed, diode, vsign, t, y, u0, slope, tu0, g_old)
        us, dus, tus = _input_in_step(times, values, interp, t + h, k, kb, u0, slope, tu0)
        _guards(model, p, input_kind, mech, blocked, stuck, fixed, diode, vsign, t + h, ynew, us, dus, tus, g_new)
        any_event = False
        for j in range(NG):
            which[j] = g_new[j] < 0.0 and g_old[j] >= 0.0
            if (not which[j]) and g_old[j] == 0.0 and j < 2 and mech == MECH_MOTION and not stuck:
                which[j] = True  # departed from a stop: look for a return to it inside the step
            if which[j]:
                any_event = True
        ev_j = -1
        theta = 1.0
        if any_event:
            theta, ev_j = _locate(
                model,
                p,
                input_kind,
                mech,
                blocked,
                stuck,
                fixed,
                diode,
                vsign,
                t,
                y,
                K,
                h,
                u0,
                slope,
                tu0,
                g_old,
                g_new,
                which,
                ytmp,
                gtmp,
                times,
                values,
                interp,
                k,
                kb,
            )
        if ev_j >= 0:
            _dense(y, K, h, theta, ytmp)
            t = t + theta * h
            for n in range(ny):
                y[n] = ytmp[n]
            if smooth:
                k, u0, slope, tu0 = _pass_smooth_knots(times, values, interp, t, k, kb, u0, slope, tu0)
            need_k1 = True
            g_valid = False
            h = h_next
            # ---- resets (docs/automaton.md, docs/ram-gp.md)
            if ev_j == 4:
                n_rev += 1
                if model == MODEL_GP:
                    n_stack = _reverse(p, y, stack, n_stack)
                    if n_stack < 0:
                        status = STATUS_STACK_FULL
                        n_stack = stack.shape[0]
                else:
                    p[P_MAG_DIRECTION] = -p[P_MAG_DIRECTION]
            elif ev_j == 5:
                n_stack = _wipe(p, stack, n_stack)
                n_wipe += 1
            elif ev_j == 3:
                if blocked:
                    blocked = False
                else:
                    blocked = True
                    if p[P_KEDDY] == 0.0:
                        y[2] = 0.0
            elif mech == MECH_MOTION and stuck:
                if ev_j == 2:
                    stuck = False
            elif mech == MECH_MOTION and ev_j == 2:
                # velocity reversal under Coulomb friction: stick if the other forces cannot move it
                y[1] = 0.0
                f = _net_rest_force(model, p, input_kind, y[0], y[2], y[3], u0 + slope * (t - tu0))
                if abs(f) <= p[P_FC]:
                    stuck = True
            elif mech == MECH_MOTION:
                if ev_j == 0:
                    z_c = p[P_ZMIN]
                    rest_mode = MECH_LOWER
                else:
                    z_c = p[P_ZMAX]
                    rest_mode = MECH_UPPER
                v_before = y[1]
                if n_contacts >= ccap:
                    c2 = np.empty((2 * ccap, 4))
                    c2[:n_contacts] = contacts[:n_contacts]
                    contacts = c2
                    ccap = 2 * ccap
                contacts[n_contacts, 0] = t
                contacts[n_contacts, 1] = z_c
                contacts[n_contacts, 2] = v_before
                contacts[n_contacts, 3] = bounce_counter
                n_contacts += 1
                y[0] = z_c
                v_after = -restitution_coefficient(p[P_GAMMA], abs(v_before), p[P_GAMMA_YIELD]) * v_before
                if p[P_GAMMA] == 0.0 or abs(v_after) < BOUNCE_REST_SPEED:
                    impact_energy += 0.5 * p[P_M] * v_before * v_before
                    y[1] = 0.0
                    mech = rest_mode
                    bounce_counter = 0
                    mech, blocked, stuck, n_stack = _pick_modes(
                        model,
                        p,
                        input_kind,
                        fixed,
                        diode,
                        y,
                        u0 + slope * (t - tu0),
                        mech,
                        blocked,
                        stuck,
                        stack,
                        n_stack,
                    )
                    if n_stack < 0:
                        status = STATUS_STACK_FULL
                        n_stack = stack.shape[0]
                    if stop_at_rest == STOP_AT_REST and mech != MECH_MOTION:
                        stop_now = True
                    elif (
                        stop_at_rest == STOP_SETTLED
                        and k >= k_const
                        and _settled(model, p, input_kind, fixed, diode, mech, y, u0 + slope * (t - tu0))
                    ):
                        stop_now = True
                else:
                    impact_energy += 0.5 * p[P_M] * (v_before * v_before - v_after * v_after)
                    y[1] = v_after
                    bounce_counter += 1
            else:
                # leaving a stop
                mech = MECH_MOTION
                y[1] = 0.0
                bounce_counter = 0
            continue
        # ---- no event: accept the step
        t = t + h
        if hit_stop:
            t = t_stop
        if smooth:
            k, u0, slope, tu0 = _pass_smooth_knots(times, values, interp, t, k, kb, u0, slope, tu0)
        for n in range(ny):
            y[n] = ynew[n]
            K[0, n] = K[6, n]
        for j in range(NG):
            g_old[j] = g_new[j]
        g_valid = True
        h = h_next
        if _algebraic(model, p, input_kind):
            Rg = gap_reluctance(y[0], p[P_RG0], p[P_DRG0], p[P_K1], p[P_K2])
            y[2] = flux_from_current_fk(u0 + slope * (t - tu0), p[P_N], Rg, p[P_RC0], p[P_PHISAT])
            need_k1 = True
            g_valid = False

    energy = np.zeros(N_ENERGY)
    energy[0] = y[I_ETERM]
    energy[1] = y[I_ERES]
    energy[2] = y[I_EEDDY]
    energy[3] = y[I_EDAMP]
    energy[4] = y[I_EFRIC]
    energy[5] = y[I_ECORE]
    energy[6] = impact_energy
    yf = np.zeros(NX + n_hidden)
    for n in range(NX):
        yf[n] = y[n]
    for j in range(n_hidden):
        yf[NX + j] = y[NY + j]
    return KernelOutput(
        status,
        t_out[:n_out],
        Y_out[:n_out],
        m_out[:n_out],
        i_out[:n_out],
        v_out[:n_out],
        contacts[:n_contacts],
        energy,
        yf,
        mech + (3 if blocked else 0),
        n_acc,
        n_rej,
        n_rhs,
        stack,
        n_stack,
        p[P_MAG_DIRECTION],
        n_rev,
        n_wipe,
    )


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FM)
def integrate_batch(
    model,
    input_kind,
    P,
    gp,
    times,
    values,
    interp,
    t_start,
    t_end,
    Y0,
    mech0,
    blocked0,
    fixed,
    diode,
    stop_at_rest,
    rtol,
    atol,
    h_max,
    max_steps,
    max_contacts,
):
    """Integrate many parameter sets in parallel (one row of ``P`` and ``Y0`` each), RAM-FK or RAM-JA.

    Returns the fields of a :class:`softlanding.sim.layout.BatchOutput` as a plain tuple (see
    :func:`integrate_unboxed`); trajectories are not stored.
    """
    n = P.shape[0]
    status = np.zeros(n, dtype=np.int64)
    first_v = np.full(n, np.nan)
    C = np.full((n, max_contacts, 4), np.nan)
    nc = np.zeros(n, dtype=np.int64)
    YF = np.zeros((n, NX))
    MF = np.zeros(n, dtype=np.int64)
    NR = np.zeros(n, dtype=np.int64)
    for r in prange(n):
        # Private copies: the hot loop passes these arrays to inner functions, and numba's atomic
        # reference counting on arrays shared between threads serializes the threads (measured:
        # 2 threads slower than 1 without the copies).
        res = integrate(
            model,
            input_kind,
            P[r].copy(),
            gp.copy(),
            times.copy(),
            values.copy(),
            interp,
            t_start,
            t_end,
            Y0[r].copy(),
            mech0[r],
            blocked0[r],
            fixed,
            diode,
            stop_at_rest,
            rtol,
            atol.copy(),
            h_max,
            max_steps,
            False,
            1,
            np.zeros(0),
            0,
            1.0,
        )
        status[r] = res.status
        cts = res.contacts
        m = cts.shape[0]
        nc[r] = m
        if m > 0:
            first_v[r] = cts[0, 2]
        for j in range(min(m, max_contacts)):
            for q in range(4):
                C[r, j, q] = cts[j, q]
        for q in range(NX):
            YF[r, q] = res.final_state[q]
        MF[r] = res.final_mode
        NR[r] = res.rhs_evaluations
    # a plain tuple, wrapped in BatchOutput by the Python caller (see integrate_unboxed)
    return status, first_v, C, nc, YF, MF, NR


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FM)
def integrate_summary_rows(
    model,
    input_kind,
    P,
    gp,
    times,
    values,
    offsets,
    interp,
    t_end,
    Y0,
    mech0,
    blocked0,
    fixed,
    diode,
    stop_at_rest,
    rtol,
    atol,
    h_max,
    max_steps,
    stack0,
    C_out,
    info,
    status,
):
    """:func:`integrate_summary` for many runs in parallel, each with its own parameters and signal.

    Row ``r`` integrates ``P[r]`` from ``Y0[r]`` (mechanical mode ``mech0[r]``) over [0, ``t_end[r]``]
    with the knots ``times[offsets[r]:offsets[r + 1]]`` and ``values[...]`` (the signals of all rows
    concatenated), and writes its contacts into ``C_out[r]``, its info into ``info[r]`` and its
    status into ``status[r]``: the same computation as one call of :func:`integrate_summary` per row.
    """
    for r in prange(P.shape[0]):
        a = offsets[r]
        b = offsets[r + 1]
        # private copies, as in integrate_batch (shared arrays serialize the threads' reference counts)
        status[r] = integrate_summary(
            model,
            input_kind,
            P[r].copy(),
            gp.copy(),
            times[a:b].copy(),
            values[a:b].copy(),
            interp,
            0.0,
            t_end[r],
            Y0[r].copy(),
            mech0[r],
            blocked0[r],
            fixed,
            diode,
            stop_at_rest,
            rtol,
            atol.copy(),
            h_max,
            max_steps,
            stack0.copy(),
            0,
            1.0,
            C_out[r],
            info[r],
        )


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FM)
def integrate_sampled_rows(
    model,
    input_kind,
    P,
    gp,
    times,
    values,
    interp,
    t_end,
    Y0,
    mech0,
    blocked0,
    fixed,
    diode,
    rtol,
    ATOL,
    h_max,
    max_steps,
    cap,
    stack0,
    n_stack0,
    direction0,
    sample_times,
    t_lo,
    t_hi,
    y_lo,
    y_hi,
    first_contact,
    status,
):
    """:func:`integrate` with its trajectory for many parameter rows under one signal, in parallel,
    each row's trajectory bracketed at ``sample_times``.

    Row ``r`` integrates ``P[r]`` from ``Y0[r]`` (mechanical mode ``mech0[r]``, tolerances
    ``ATOL[r]``) over [0, ``t_end``] exactly as one :func:`integrate` call with ``record`` set. For
    sample k it writes the recorded step around ``sample_times[k]`` - the step index i chosen as
    :func:`softlanding.sim.result.sample_trajectory` chooses it - as ``t_lo[r, k], t_hi[r, k]`` (times
    i and i + 1) and ``y_lo[r, k], y_hi[r, k]`` (the states there): gathered values only, no arithmetic,
    so that the caller interpolates in the IEEE arithmetic of that function (the fast-math flags of
    this module would round differently). The time of the first contact goes into
    ``first_contact[r]`` (inf: none), the status into ``status[r]``.
    """
    for r in prange(P.shape[0]):
        res = integrate(
            model,
            input_kind,
            P[r].copy(),
            gp.copy(),
            times.copy(),
            values.copy(),
            interp,
            0.0,
            t_end,
            Y0[r].copy(),
            mech0[r],
            blocked0[r],
            fixed,
            diode,
            0,
            rtol,
            ATOL[r].copy(),
            h_max,
            max_steps,
            True,
            cap,
            stack0.copy(),
            n_stack0,
            direction0,
        )
        status[r] = res.status
        first_contact[r] = res.contacts[0, 0] if res.contacts.shape[0] > 0 else np.inf
        n = res.time.size
        if res.status == 0 and n >= 2:
            for k in range(sample_times.size):
                i = np.searchsorted(res.time, sample_times[k], side="right") - 1
                i = min(max(i, 0), n - 2)
                t_lo[r, k] = res.time[i]
                t_hi[r, k] = res.time[i + 1]
                for c in range(y_lo.shape[2]):
                    y_lo[r, k, c] = res.state[i, c]
                    y_hi[r, k, c] = res.state[i + 1, c]


@njit(cache=True, error_model="numpy", fastmath=_FM)
def integrate_unboxed(
    model,
    input_kind,
    p,
    gp,
    times,
    values,
    interp,
    t_start,
    t_end,
    y0,
    mech0,
    blocked0,
    fixed,
    diode,
    stop_at_rest,
    rtol,
    atol,
    h_max,
    max_steps,
    record,
    cap,
    stack0,
    n_stack0,
    direction0,
):
    """:func:`integrate` for a caller in Python: the results as a plain tuple, in the order of
    :class:`softlanding.sim.layout.KernelOutput` (which the caller builds from it).

    Returning a named tuple to Python runs its Python constructor while the compiled call returns;
    a Ctrl-C arriving then raises inside that constructor, which numba's return path does not
    check, and the process dies with a segmentation fault (measured: 4 of 6 interrupted Monte Carlo
    studies). A plain tuple is returned without running Python code.
    """
    r = integrate(
        model,
        input_kind,
        p,
        gp,
        times,
        values,
        interp,
        t_start,
        t_end,
        y0,
        mech0,
        blocked0,
        fixed,
        diode,
        stop_at_rest,
        rtol,
        atol,
        h_max,
        max_steps,
        record,
        cap,
        stack0,
        n_stack0,
        direction0,
    )
    return (
        r.status,
        r.time,
        r.state,
        r.mode,
        r.current,
        r.voltage,
        r.contacts,
        r.energy,
        r.final_state,
        r.final_mode,
        r.accepted_steps,
        r.rejected_steps,
        r.rhs_evaluations,
        r.stack,
        r.n_stack,
        r.direction,
        r.reversals,
        r.wipe_outs,
    )


@njit(cache=True, error_model="numpy", fastmath=_FM)
def integrate_summary(
    model,
    input_kind,
    p,
    gp,
    times,
    values,
    interp,
    t_start,
    t_end,
    y0,
    mech0,
    blocked0,
    fixed,
    diode,
    stop_at_rest,
    rtol,
    atol,
    h_max,
    max_steps,
    stack0,
    n_stack0,
    direction0,
    C_out,
    info,
):
    """Like :func:`integrate` without a trajectory, writing into caller-owned buffers.

    Returning numpy arrays from compiled code to Python costs ~1.5 µs each, more than a short
    simulation; this entry point returns only the status. ``C_out[m, 4]`` receives the first ``m``
    contacts, ``info`` (length ``layout.N_INFO``) the energy, final state and mode, the number of
    contacts (all, even beyond m), the step counts and the RAM-GP memory size and direction
    (``layout.INFO_*``).
    """
    res = integrate(
        model,
        input_kind,
        p,
        gp,
        times,
        values,
        interp,
        t_start,
        t_end,
        y0,
        mech0,
        blocked0,
        fixed,
        diode,
        stop_at_rest,
        rtol,
        atol,
        h_max,
        max_steps,
        False,
        1,
        stack0,
        n_stack0,
        direction0,
    )
    cts = res.contacts
    m = cts.shape[0]
    for j in range(min(m, C_out.shape[0])):
        for q in range(4):
            C_out[j, q] = cts[j, q]
    for q in range(N_ENERGY):
        info[INFO_ENERGY + q] = res.energy[q]
    for q in range(NX):
        info[INFO_FINAL_STATE + q] = res.final_state[q]
    info[INFO_FINAL_MODE] = res.final_mode
    info[12] = 0.0
    info[INFO_N_CONTACTS] = m
    info[INFO_ACCEPTED] = res.accepted_steps
    info[INFO_REJECTED] = res.rejected_steps
    info[INFO_RHS] = res.rhs_evaluations
    if info.shape[0] >= N_INFO:
        info[INFO_N_STACK] = res.n_stack
        info[INFO_DIRECTION] = res.direction
        info[INFO_REVERSALS] = res.reversals
        info[INFO_WIPE_OUTS] = res.wipe_outs
    return res.status
