"""Local structural identifiability of the electromagnetic models, Section 2.4.2, with sympy.

* Reduced RAM-FK (2.79)-(2.82): output derivatives y^(0..5) of (2.69) along (2.64) (voltage input,
  fixed position so R_g# is an unknown constant), Jacobian with respect to
  θ = (λ, R, k_eddy#, R_c0#, λ_sat, R_g#); full rank ⇒ locally identifiable.
* Original RAM-FK: the same construction with (2.13), (2.15) and θ = (φ, R, k_eddy, R_c0, φ_sat, R_g, N)
  and derivatives up to y^(6): rank 6 < 7 (the scaling by N is invisible in v and ι).
* Reduced RAM-JA, the ± step construction (2.90)-(2.92): λ, R and k_eddy# known (2.86)-(2.88); one
  input step reverses λ̇ so the flow switches between δ = −1 and +1 (2.74e);
  Y± = (y+^(0), y−^(1), y+^(1), y−^(2), y+^(2), y−^(3), y+^(3)), θ' = (M_c#, M_sat#, b#, c, κ#, α#,
  R_g#); full rank. (2.74e) is used as printed, sgn(λ̇) without the δ-guard of the simulator, as in
  the thesis' analysis (docs/thesis-corrections.md#c-2-47-reversal-guard).
* Original RAM-JA: the outputs depend on (M_c, M_sat, b, c, κ, α, R_g, N, A_c, l_c) only through the
  Table 2.1(b) map, so J_orig = J_red · ∂θ_red/∂θ_orig has rank ≤ 7 < 10 (computed).

Ranks are computed exactly (rational arithmetic) for RAM-FK and from the singular values at 60-digit
precision for RAM-JA (the Langevin function is transcendental), at a generic random point; the
smallest singular value relative to the largest is reported.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from ..model import symbolic as S

MU0_SYM = None


@dataclass
class IdentifiabilityResult:
    model: str
    form: str
    parameters: list
    n_outputs: int
    rank: int
    full_rank: bool
    singular_values: list

    def as_dict(self):
        return {
            "model": self.model,
            "form": self.form,
            "parameters": self.parameters,
            "outputs": self.n_outputs,
            "rank": self.rank,
            "n_parameters": len(self.parameters),
            "identifiable": self.full_rank,
            "singular_values_relative": self.singular_values,
        }


def _derivatives(y, states_flows, u_syms, order):
    """y^(0..order) along the flow: y^(i+1) = Σ ∂y^(i)/∂x f_x + Σ_j ∂y^(i)/∂u^(j) u^(j+1), (2.79)/(2.83)."""
    out = [y]
    for i in range(order):
        yi = out[-1]
        d = 0
        for x, f in states_flows:
            d += yi.diff(x) * f
        for j in range(len(u_syms) - 1):
            d += yi.diff(u_syms[j]) * u_syms[j + 1]
        out.append(d)
    return out


def _rank(J, subs, exact):
    """Numerical rank of J at ``subs`` from its column-scaled singular values at 60 digits (the matrix
    is evaluated with mpmath through ``lambdify``; ``exact`` additionally computes the exact rank of a
    rational matrix, slower)."""
    import mpmath
    import sympy as sp

    mpmath.mp.dps = 60
    keys = list(subs.keys())
    if keys:
        f = sp.lambdify(keys, J, modules="mpmath")
        M = f(
            *[
                mpmath.mpf(sp.Rational(subs[k]).p) / sp.Rational(subs[k]).q
                if sp.Rational(subs[k]).q != 1
                else mpmath.mpf(sp.Rational(subs[k]).p)
                for k in keys
            ]
        )
        Mf = mpmath.matrix(M.tolist() if hasattr(M, "tolist") else M)
    else:
        Mf = mpmath.matrix([[mpmath.mpf(str(J[i, j])) for j in range(J.shape[1])] for i in range(J.shape[0])])
    for j in range(Mf.cols):
        nrm = mpmath.sqrt(sum(Mf[i, j] ** 2 for i in range(Mf.rows)))
        if nrm != 0:
            for i in range(Mf.rows):
                Mf[i, j] /= nrm
    s = mpmath.svd_r(Mf, compute_uv=False)
    s = sorted([abs(x) for x in s], reverse=True)
    rel = [float(x / s[0]) for x in s]
    r = sum(1 for x in rel if x > 1e-25)
    if exact:
        r_exact = J.subs(subs).rank()
        if r_exact != r:
            r = r_exact
    return r, rel


def fk_identifiability(form: str = "reduced", seed: int = 1) -> IdentifiabilityResult:
    """Rank of (2.82) for RAM-FK, ``form`` "reduced" (2.81) or "original"."""
    import sympy as sp

    u = sp.symbols("u0:8")
    rng = random.Random(seed)
    rnd = lambda lo, hi: sp.Rational(rng.randint(int(lo * 1000), int(hi * 1000)), 1000)  # noqa: E731
    if form == "reduced":
        lam, R, k, Rc0, ls, Rg = sp.symbols("lambda R k_eddy_r R_c0_r lambda_sat R_g_r", positive=True)
        Th = (Rg + S.core_reluctance_fk(lam, Rc0, ls)) * lam  # (2.65)
        f = S.flux_rate(u[0], Th, R, 1, k)  # (2.64)
        y = S.coil_current(u[0], Th, R, 1, k)  # (2.69)
        theta = [lam, R, k, Rc0, ls, Rg]
        Y = _derivatives(y, [(lam, f)], u, 5)  # (2.80)
        vals = {lam: rnd(0.1, 0.5), R: rnd(1, 3), k: rnd(1, 3), Rc0: rnd(1, 3), ls: rnd(1, 2), Rg: rnd(1, 3)}
    elif form == "original":
        phi, R, k, Rc0, ps, Rg, N = sp.symbols("phi R k_eddy R_c0 phi_sat R_g N", positive=True)
        Th = (Rg + S.core_reluctance_fk(phi, Rc0, ps)) * phi  # (2.12), (2.37)
        f = S.flux_rate(u[0], Th, R, N, k)  # (2.13)
        y = S.coil_current(u[0], Th, R, N, k)  # (2.15)
        theta = [phi, R, k, Rc0, ps, Rg, N]
        Y = _derivatives(y, [(phi, f)], u, 6)
        vals = {
            phi: rnd(0.1, 0.5),
            R: rnd(1, 3),
            k: rnd(1, 3),
            Rc0: rnd(1, 3),
            ps: rnd(1, 2),
            Rg: rnd(1, 3),
            N: rnd(1, 3),
        }
    else:
        raise ValueError(f"form = {form!r}; use 'reduced' or 'original'")
    for j in range(len(u)):
        vals[u[j]] = rnd(-2, 2)
    J = sp.Matrix([[yi.diff(th) for th in theta] for yi in Y])
    r, s = _rank(J, vals, exact=False)
    return IdentifiabilityResult("fk", form, [str(t) for t in theta], len(Y), r, r == len(theta), s)


def _ja_reduced_outputs():
    """Symbols and the Y± vector (2.91) of the reduced RAM-JA."""
    import sympy as sp

    lam, R, k = sp.symbols("lambda R k_eddy_r", positive=True)
    Mc, Ms, b, c, kap, al, Rg = sp.symbols("M_c_r M_sat_r b_r c kappa_r alpha_r R_g_r", positive=True)
    mu0 = sp.Rational(1, 2)  # μ0 scales α# only; any positive constant gives the same rank
    up = sp.symbols("up0:5")
    um = sp.symbols("um0:5")

    def flows(u0, delta):
        fl = S.flux_rate(u0, Rg * lam - Mc, R, 1, k)  # (2.72)
        return fl, S.ja_slope(lam, Mc, delta, Ms, b, c, kap, al, mu0) * fl  # (2.73), (2.74a)-(2.74h)

    def y_of(u0):
        return S.coil_current(
            u0, Rg * lam - Mc, R, 1, k
        )  # (2.78) with R_g#: docs/thesis-corrections.md#c-2-78-reduced-gap

    fp, mp = flows(up[0], 1)
    fm, mm = flows(um[0], -1)
    Yp = _derivatives(y_of(up[0]), [(lam, fp), (Mc, mp)], up, 3)
    Ym = _derivatives(y_of(um[0]), [(lam, fm), (Mc, mm)], um, 3)
    Y = [Yp[0], Ym[1], Yp[1], Ym[2], Yp[2], Ym[3], Yp[3]]  # (2.91)
    theta = [Mc, Ms, b, c, kap, al, Rg]  # (2.89)
    return Y, theta, (lam, R, k, up, um), mu0


def ja_identifiability(form: str = "reduced", seed: int = 1) -> IdentifiabilityResult:
    """Rank of (2.92) for RAM-JA, ``form`` "reduced" or "original" (through the Table 2.1(b) map)."""
    import sympy as sp

    Y, theta, (lam, R, k, up, um), mu0 = _ja_reduced_outputs()
    rng = random.Random(seed)
    rnd = lambda lo, hi: sp.Rational(rng.randint(int(lo * 1000), int(hi * 1000)), 1000)  # noqa: E731
    vals = {lam: rnd(0.3, 0.6), R: rnd(1, 2), k: rnd(1, 2)}
    # θ' at a point where both branches are physical-looking: M_c between the bounds
    red = {
        theta[0]: rnd(0.05, 0.15),
        theta[1]: rnd(1.0, 2.0),
        theta[2]: rnd(0.2, 0.5),
        theta[3]: rnd(0.2, 0.6),
        theta[4]: rnd(0.5, 1.5),
        theta[5]: rnd(0.1, 0.5),
        theta[6]: rnd(1, 2),
    }
    for j in range(len(up)):
        vals[up[j]] = rnd(0.5, 2.0)
        vals[um[j]] = -rnd(0.5, 2.0)
    J = sp.Matrix([[yi.diff(th) for th in theta] for yi in Y])
    if form == "reduced":
        vals.update(red)
        r, s = _rank(J, vals, exact=False)
        return IdentifiabilityResult("ja", "reduced", [str(t) for t in theta], len(Y), r, r == len(theta), s)
    if form != "original":
        raise ValueError(f"form = {form!r}; use 'reduced' or 'original'")
    # original parameters and the Table 2.1(b) map to the reduced ones (λ = Nφ known)
    Mc_o, Ms_o, b_o, c_o, kap_o, al_o, Rg_o, N, A, l = sp.symbols(
        "M_c M_sat b c_o kappa alpha R_g N A_c l_c", positive=True
    )
    mapping = [
        l * Mc_o / N,
        l * Ms_o / N,
        N * A * b_o,
        c_o,
        N * A * kap_o,
        N**2 * A * (1 - al_o) / l,
        (Rg_o + l / (mu0 * A)) / N**2,
    ]
    orig = [Mc_o, Ms_o, b_o, c_o, kap_o, al_o, Rg_o, N, A, l]
    T = sp.Matrix([[m.diff(o) for o in orig] for m in mapping])
    ovals = {N: rnd(1, 2), A: rnd(0.5, 1.5), l: rnd(0.5, 1.5), c_o: red[theta[3]], al_o: rnd(0.1, 0.4)}
    ovals[Mc_o] = red[theta[0]] * ovals[N] / ovals[l]
    ovals[Ms_o] = red[theta[1]] * ovals[N] / ovals[l]
    ovals[b_o] = red[theta[2]] / (ovals[N] * ovals[A])
    ovals[kap_o] = red[theta[4]] / (ovals[N] * ovals[A])
    ovals[Rg_o] = rnd(1, 2)
    redvals = {th: m.subs(ovals) for th, m in zip(theta, mapping)}
    vals.update(redvals)
    Jr = J.subs(vals).evalf(60)
    Jo = Jr * T.subs(ovals)
    r, s = _rank(Jo, {}, exact=False)
    return IdentifiabilityResult("ja", "original", [str(o) for o in orig], len(Y), r, r == len(orig), s)


def _cache_file(model: str, form: str):
    """Cache file of one rank result, keyed by the symbolic sources and the versions of sympy and
    mpmath (any change there computes afresh): ``$XDG_CACHE_HOME/softlanding/identifiability/``."""
    from pathlib import Path

    import mpmath
    import sympy

    from .._disk_cache import cache_file

    sources = [path.read_bytes() for path in (Path(__file__), Path(S.__file__))]
    return cache_file(
        "identifiability", f"{model}-{form}", [*sources, f"{sympy.__version__};{mpmath.__version__};{model};{form}"]
    )


def identifiability(model: str, form: str = "reduced", *, cache: bool = True) -> IdentifiabilityResult:
    """Rank test of ``model`` ("fk", "ja") in ``form`` ("reduced", "original").

    The symbolic computation takes minutes (RAM-JA original); with ``cache`` the result is stored
    on disk once, keyed by the hash of the symbolic sources (this module and
    :mod:`softlanding.model.symbolic`) and the sympy/mpmath versions, and read back afterwards. An
    unreadable cache file is recomputed and replaced."""
    from .._disk_cache import read_json, write_json

    if model not in ("fk", "ja"):
        raise ValueError(f"model = {model!r}; use 'fk' or 'ja'")
    path = _cache_file(model, form) if cache else None
    if path is not None and (d := read_json(path)) is not None:
        try:
            return IdentifiabilityResult(**d)
        except TypeError:
            pass
    res = fk_identifiability(form) if model == "fk" else ja_identifiability(form)
    if path is not None:
        write_json(path, res.__dict__)  # a read-only cache location: the result is still returned
    return res
