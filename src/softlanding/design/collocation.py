"""Independent check of the POS/EOS solutions by direct collocation (CasADi + IPOPT).

The same optimal-control problem as :mod:`softlanding.design.optimal` — dynamics (3.40)-(3.41),
running costs V1 (3.26), V2 (3.37b) with the same smooth saturation of (3.30), V3 (3.38)-(3.43)
or the energy cost (3.61), boundary conditions (3.8) and (3.9)/(3.60) — is transcribed into a
nonlinear program: Legendre-Gauss-Radau collocation of degree 3 on a uniform grid, the input
piecewise constant per interval with the hard bounds u_lb ≤ u ≤ u_ub (no smoothing, no
costates), solved by IPOPT. The model equations are those of :mod:`softlanding.model.symbolic`,
built on CasADi symbols (the text the sympy derivation of the BVP is built from, in another
namespace), and every derivative comes from CasADi's automatic differentiation: what the check
keeps independent is the transcription and the solver, not the model equations (which the tests
check against the independent scipy simulator :mod:`softlanding.sim.reference`).

CasADi is an optional dependency: ``pip install 'softlanding[casadi]'``.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import ParameterError
from ..model import symbolic as S
from ..model.reluctance import gap_reluctance_d1
from .optimal import (
    DEFAULT_SIGMA_Z,
    DEFAULT_T_FINAL,
    DEFAULT_WEIGHTS,
    OptimalControlError,
    takeoff_flux,
)

__all__ = ["CollocationResult", "solve_collocation", "casadi_available"]


def casadi_available() -> bool:
    """True if CasADi can be imported."""
    try:
        import casadi  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class CollocationResult:
    """Direct-collocation solution.

    Attributes
    ----------
    time : ndarray [s]
        Grid points (interval boundaries).
    z, v, phi : ndarray
        States at the grid points [m], [m/s], [Wb].
    u : ndarray
        Input per interval [V] (length n_intervals; held on [time[k], time[k+1])).
    cost : float
        Optimal value of the discretized cost (J1 + J2 + J3, or ∫ u² dt for EOS).
    cost_terms : dict
        J1, J2, J3 and input_energy from the collocation quadrature.
    expected_contact_velocity, expected_bounced_acceleration : float
        E[|V_c|] (3.20) and E[|A_b|] (3.31) (hard saturation) by the same quadrature [m/s], [m/s²].
    energy : float
        ∫ u ι dt with ι from (3.44) [J].
    converged : bool
        IPOPT reported success.
    solve_time : float [s]
    message : str
    """

    operation: str
    method: str
    time: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)
    phi: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    cost: float
    cost_terms: dict
    expected_contact_velocity: float
    expected_bounced_acceleration: float
    energy: float
    converged: bool
    solve_time: float
    message: str
    settings: dict = field(default_factory=dict, repr=False)


def _model(ca, a, method, operation, sigma_z, mu_z, weights, p_contact, eps_acc):
    """CasADi functions of the dynamics and the running costs (the model of :mod:`..model.symbolic`)."""
    z = ca.SX.sym("z")
    v = ca.SX.sym("v")
    phi = ca.SX.sym("phi")
    u = ca.SX.sym("u")
    Rg = S.gap_reluctance(z, a.R_g0, a.dR_g0, a.k1, a.k2, log=ca.log)  # (3.41), (2.30)
    dRg = ca.gradient(Rg, z)
    # (3.41) with φ ≥ 0 (a bound of the NLP): the current stays non-negative (Assumption 3.3) and |φ|
    # would put a kink into the NLP where the optimal flux comes close to zero
    Rc = S.core_reluctance_fk(phi, a.R_c0, a.phi_sat)  # (2.37)
    acc = (S.passive_force(z, v, a.k_sp, a.z_sp, a.c_f) + S.magnetic_force(dRg, phi)) / a.m_mov  # (3.40a)
    dphi = S.flux_rate(u, (Rg + Rc) * phi, a.R, a.N, a.k_eddy)  # (3.40b)
    a_b = ca.substitute(acc, v, 0)  # (3.27), v_b = 0
    s = -1.0 if operation == "making" else 1.0
    a_sat_smooth = 0.5 * (a_b - s * ca.sqrt(a_b**2 + eps_acc**2))
    a_sat_hard = ca.if_else(s * a_b <= 0, a_b, 0)  # (3.30)
    rho = ca.exp(-((z - mu_z) ** 2) / (2 * sigma_z**2)) / (sigma_z * math.sqrt(2 * math.pi))  # (3.57)
    h = (Rg + Rc) * phi / a.N  # (3.43)
    h_dot = ca.gradient(h, z) * v + ca.gradient(h, phi) * dphi  # (3.39)
    current = S.coil_current(u, (Rg + Rc) * phi, a.R, a.N, a.k_eddy)  # (3.44)
    w1, w2, w3 = weights
    V1 = w1 / p_contact * v**2 * rho
    V2 = -w2 / p_contact * v * a_sat_smooth * rho
    V3 = w3 * h_dot**2
    x = ca.vertcat(z, v, phi)
    f = ca.Function("f", [x, u], [ca.vertcat(v, acc, dphi)])
    if method == "pos":
        L = V1 + V2 + V3
    else:
        L = u**2
    terms = ca.Function(
        "terms",
        [x, u],
        [
            ca.vertcat(
                V1,
                V2,
                V3,
                u**2,
                v**2 * rho / p_contact,
                ca.fabs(v) * ca.fabs(a_sat_hard) * rho / p_contact,
                u * current,
            )
        ],
    )
    return f, ca.Function("L", [x, u], [L]), terms


def solve_collocation(
    actuator,
    operation: str = "making",
    method: str = "pos",
    *,
    sigma_z: float = DEFAULT_SIGMA_Z,
    t_final: float = DEFAULT_T_FINAL,
    weights: Sequence[float] = DEFAULT_WEIGHTS,
    voltage_bounds: tuple[float, float] | None = None,
    eps_acc: float = 1.0,
    n_intervals: int = 200,
    sigma_continuation: Sequence[float] | None = None,
    max_iter: int = 3000,
    print_level: int = 0,
    ipopt_options: dict | None = None,
) -> CollocationResult:
    """Solve the POS or EOS problem by direct collocation with IPOPT.

    Parameters
    ----------
    actuator, operation, method, sigma_z, t_final, weights, voltage_bounds
        As in :func:`softlanding.design.optimal.solve_optimal`.
    eps_acc : float
        Smoothing width of the bounced-acceleration saturation (3.30) [m/s²] (same as the BVP).
    n_intervals : int
        Number of uniform collocation intervals over [0, t_f].
    sigma_continuation : sequence of float, optional
        Wider contact-position deviations solved first, each warm-starting the next. Default:
        none (a direct solve from a quintic guess); if that fails for POS, the solve is repeated
        through 1.5e-4, 7e-5, 3.5e-5 m.
    max_iter : int
        IPOPT iteration limit per solve.

    Returns
    -------
    CollocationResult

    Raises
    ------
    ImportError
        If CasADi is not installed.
    OptimalControlError
        If IPOPT does not converge.
    """
    try:
        import casadi as ca
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("the collocation check needs CasADi: pip install 'softlanding[casadi]'") from exc
    if operation not in ("making", "breaking"):
        raise ParameterError(f"operation = {operation!r}: use 'making' or 'breaking'")
    if method not in ("pos", "eos"):
        raise ParameterError(f"method = {method!r}: use 'pos' or 'eos'")
    if not (sigma_z > 0 and t_final > 0 and n_intervals >= 10):
        raise ParameterError("sigma_z and t_final must be positive and n_intervals >= 10")
    a = actuator
    if voltage_bounds is None:
        voltage_bounds = (a.u_min, a.u_max)
    u_lb, u_ub = (float(x) for x in voltage_bounds)
    making = operation == "making"
    z0, mu_z = (a.z_max, a.z_min) if making else (a.z_min, a.z_max)
    zf = mu_z
    p_contact = 0.5
    phi0, phif = takeoff_flux(a, z0), takeoff_flux(a, zf)
    T = float(t_final)
    n = int(n_intervals)
    h = T / n
    # Radau collocation points and the matrices of the Lagrange basis
    d = 3
    tau = np.append(0.0, ca.collocation_points(d, "radau"))
    C = np.zeros((d + 1, d + 1))
    Dend = np.zeros(d + 1)
    B = np.zeros(d + 1)
    for j in range(d + 1):
        coeff = np.poly1d([1.0])
        for r in range(d + 1):
            if r != j:
                coeff *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        Dend[j] = coeff(1.0)
        dcoeff = np.polyder(coeff)
        for r in range(d + 1):
            C[j, r] = dcoeff(tau[r])
        B[j] = np.polyint(coeff)(1.0)

    # scaling of the decision variables
    zs, vs, ps, us = 1e-3, 1.0, a.phi_sat, max(abs(u_lb), abs(u_ub))
    sig_path = (list(sigma_continuation) if sigma_continuation is not None else []) + [sigma_z]

    # initial guess: quintic rest-to-rest motion with the quasi-static flux
    tg = np.linspace(0.0, 1.0, n + 1)
    sm = 10 * tg**3 - 15 * tg**4 + 6 * tg**5
    zg = z0 + (zf - z0) * sm
    vg = (zf - z0) * (30 * tg**2 - 60 * tg**3 + 30 * tg**4) / T
    ag = (zf - z0) * (60 * tg - 180 * tg**2 + 120 * tg**3) / T**2

    d1 = np.array([gap_reluctance_d1(float(zz), a.R_g0, a.dR_g0, a.k1, a.k2) for zz in zg])
    pg = np.sqrt(np.maximum(2 * (a.k_sp * (a.z_sp - zg) - a.c_f * vg - a.m_mov * ag) / d1, (1e-3 * a.phi_sat) ** 2))
    guess_X0 = np.vstack([zg / zs, vg / vs, np.minimum(pg, 0.95 * a.phi_sat) / ps])
    guess_U0 = np.zeros(n)

    def run(path, guess_X, guess_U):
        stats = Xc_val = terms = None
        for sig in path:
            f, L, terms = _model(
                ca, a, method, operation, sig, mu_z, tuple(float(w) for w in weights), p_contact, eps_acc
            )
            opti = ca.Opti()
            X = opti.variable(3, n + 1)
            Xc = [opti.variable(3, n) for _ in range(d)]
            U = opti.variable(1, n)
            S = ca.DM([zs, vs, ps])
            J = 0
            for k in range(n):
                xk = X[:, k] * S
                xend = Dend[0] * xk
                for j in range(1, d + 1):
                    xp = C[0, j] * xk
                    for r in range(d):
                        xp = xp + C[r + 1, j] * Xc[r][:, k] * S
                    xj = Xc[j - 1][:, k] * S
                    uk = U[0, k] * us
                    opti.subject_to(h * f(xj, uk) / S == xp / S)
                    J = J + B[j] * L(xj, uk) * h
                    xend = xend + Dend[j] * xj
                opti.subject_to(X[:, k + 1] == xend / S)
            opti.subject_to(opti.bounded(u_lb / us, U, u_ub / us))
            opti.subject_to(opti.bounded(min(z0, zf) / zs * 0.5, X[0, :], max(z0, zf) / zs * 1.05))
            opti.subject_to(opti.bounded(0.0, X[2, :], 0.99 * a.phi_sat / ps))
            for r in range(d):
                opti.subject_to(opti.bounded(min(z0, zf) / zs * 0.5, Xc[r][0, :], max(z0, zf) / zs * 1.05))
                opti.subject_to(opti.bounded(0.0, Xc[r][2, :], 0.99 * a.phi_sat / ps))
            opti.subject_to(X[:, 0] == ca.DM([z0 / zs, 0.0, phi0 / ps]))  # (3.8)
            opti.subject_to(X[0, n] == zf / zs)  # (3.9)
            if method == "eos":
                opti.subject_to(X[1, n] == 0.0)  # (3.60)
                opti.subject_to(X[2, n] == phif / ps)
            jscale = 1.0 / max(float(weights[0]) * 0.1, 1.0) if method == "pos" else 1.0
            opti.minimize(J * jscale)
            opti.set_initial(X, guess_X)
            for r in range(d):
                opti.set_initial(Xc[r], 0.5 * (guess_X[:, :-1] + guess_X[:, 1:]))
            opti.set_initial(U, guess_U)
            opti.solver(
                "ipopt",
                {"print_time": False},
                {
                    "print_level": print_level,
                    "max_iter": max_iter,
                    "tol": 1e-8,
                    "acceptable_tol": 1e-5,
                    "acceptable_iter": 10,
                    "mu_strategy": "adaptive",
                    "sb": "yes",
                    **(ipopt_options or {}),
                },
            )
            try:
                sol = opti.solve()
            except RuntimeError as exc:
                raise OptimalControlError(
                    f"collocation ({method.upper()} {operation}, sigma_z = {sig:g} m, {n} intervals): IPOPT did not "
                    f"converge ({opti.stats().get('return_status', exc)}); raise max_iter or n_intervals"
                ) from None
            stats = sol.stats()
            guess_X = np.array(sol.value(X)).reshape(3, n + 1)
            guess_U = np.array(sol.value(U)).reshape(n)
            Xc_val = [np.array(sol.value(Xc[r])).reshape(3, n) for r in range(d)]
        return guess_X, guess_U, Xc_val, stats, terms

    t_start = _time.perf_counter()
    try:
        guess_X, guess_U, Xc_val, stats, terms = run(sig_path, guess_X0, guess_U0)
    except OptimalControlError:
        if sigma_continuation is not None or method != "pos":
            raise
        # fall back on a continuation from wider contact densities
        sig_path = [s for s in (1.5e-4, 7e-5, 3.5e-5) if s > sigma_z] + [sigma_z]
        guess_X, guess_U, Xc_val, stats, terms = run(sig_path, guess_X0, guess_U0)
    solve_time = _time.perf_counter() - t_start
    # quadrature of the cost terms with the collocation weights
    acc_terms = np.zeros(7)
    for k in range(n):
        for j in range(1, d + 1):
            xj = Xc_val[j - 1][:, k] * np.array([zs, vs, ps])
            acc_terms += B[j] * h * np.array(terms(xj, guess_U[k] * us)).ravel()
    J1, J2, J3, u2, ev, ea, energy = (float(x) for x in acc_terms)
    cost = (J1 + J2 + J3) if method == "pos" else u2
    t = np.linspace(0.0, T, n + 1)
    return CollocationResult(
        operation=operation,
        method=method,
        time=t,
        z=guess_X[0] * zs,
        v=guess_X[1] * vs,
        phi=guess_X[2] * ps,
        u=guess_U * us,
        cost=cost,
        cost_terms={"J1": J1, "J2": J2, "J3": J3, "input_energy": u2},
        expected_contact_velocity=ev,
        expected_bounced_acceleration=ea,
        energy=energy,
        converged=bool(stats.get("success", False)),
        solve_time=solve_time,
        message=f"IPOPT: {stats.get('return_status')}, {stats.get('iter_count')} iterations (last solve)",
        settings={
            "n_intervals": n,
            "degree": d,
            "sigma_path": sig_path,
            "eps_acc": eps_acc,
            "voltage_bounds": [u_lb, u_ub],
            "weights": list(weights),
        },
    )
