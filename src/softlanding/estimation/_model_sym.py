"""Symbolic derivation of the discrete estimation model of Chapter 6 (sympy, development time).

The transition function **f** (6.7), (6.10)-(6.14), its ablated forms (6.41)-(6.43) and the
current output h# (6.2), (6.16) are written with sympy and differentiated with respect to the state
``x = (z#_k, z#_{k-1}, λ_k, e_ι,k, e_F,k)`` (6.6), giving the state transition matrix F_k (6.21)
and the observation row H_k (6.24). The expressions are printed (after common-subexpression
elimination) as scalar numba code into :mod:`softlanding.estimation._model_generated`, which is
part of the source tree: importing the estimators never imports sympy. The test suite regenerates
the text and checks that the stored module is up to date, and checks the Jacobians against finite
differences (``python -m softlanding.estimation._model_sym`` rewrites the module).

Model pieces, in the reduced variables of (6.1)-(6.4), built from the model equations of
:mod:`softlanding.model.symbolic`:

* gap reluctance R_g#(z#) = R_g(z)/N² + ΔR_g + (z# − ½) ΔR'_g with z = z_min + l_z z#,
  R_g of (2.30) (parameters R_g0# = R_g0/N², R'_g0# = R'_g0/N², k1, k2), and the offsets
  ΔR_g = mean(R_g#) ε7, ΔR'_g = mean(R'_g#) ε8 of the perturbation (6.48)-(6.49)
  (zero for the nominal model); R'_g#(z#) = dR_g#/dz# is its derivative, (6.4), (6.49);
* core reluctance R_c#(λ) = R_c0# / (1 − |λ|/λ_sat), (6.40), written with |λ| = s λ where
  ``s = sgn(λ)`` is an argument (so the derivative needs no sign function; d(R_c# λ)/dλ is
  continuous at λ = 0);
* current h# = (R_g# + R_c#) λ + e_ι, (6.2);
* acceleration f_v# = (k_sp# (z_sp# − z#) − c_f# v# − ½ R'_g# λ² + e_F) / m#, (6.3), (6.38);
* position transition (6.10) with v#_{k−1} = (z#_{k−1} − z#_{k−2}) / T_s (6.11): cases
  ``lower`` (q = 1), ``motion`` (q = 2), ``upper`` (q = 3); for ERTSS\\e_F the cases of (6.43)
  (2 z#_{k−1} − z#_{k−2} in the motion case, as (6.10): docs/thesis-corrections.md#c-6-43-verlet);
* flux linkage transition (6.13) with the sign of (2.1) (docs/thesis-corrections.md#c-6-13-flux-sign):
  λ_k = λ_{k−1} + T_s (v_coil,k − R h#);
* error states (6.14) (full model), e_ι ≡ 0 for ERTSS\\e_ι (6.41), e_F ≡ 0 for ERTSS\\e_F (6.42).
"""

from __future__ import annotations

import sys
from pathlib import Path

import sympy as sp

from ..model import symbolic as S

#: Order of the parameter vector of the estimation model (see :func:`softlanding.estimation.model.pack`).
PARAMETER_NAMES = (
    "m_mov",
    "k_sp",
    "z_sp",
    "c_f",
    "R_c0",
    "lambda_sat",
    "R",
    "Ts",
    "R_g0",
    "dR_g0",
    "k1",
    "k2",
    "z_min",
    "l_z",
    "Rg_offset",
    "dRg_offset",
)

STATE_NAMES = ("z", "zp", "lam", "ei", "eF")

#: Model variants: the full model and the two ablations of Section 6.4.2.
VARIANTS = ("full", "no_ei", "no_ef")
#: Position-transition cases of (6.10) by contact state q = 1, 2, 3.
CASES = ("lower", "motion", "upper")

GENERATED_PATH = Path(__file__).with_name("_model_generated.py")


def _symbols():
    x = sp.symbols("z zp lam ei eF", real=True)
    vc = sp.Symbol("vc", real=True)
    s = sp.Symbol("slam", real=True)
    p = sp.symbols(" ".join(PARAMETER_NAMES), real=True)
    return x, vc, s, dict(zip(PARAMETER_NAMES, p))


def model():
    """The symbolic pieces of the estimation model (see the module docstring).

    Returns
    -------
    dict
        ``x`` (state symbols), ``vc`` (coil voltage), ``s`` (sign of λ), ``p`` (parameters),
        ``Rg``, ``dRg`` (functions of z#), ``Rc`` (of λ), ``h`` (6.2), ``f_v`` (callable
        ``f_v(z, v, lam, eF)``, (6.3)), and ``f[variant][case]`` (list of 5 expressions, (6.7)).
    """
    (z, zp, lam, ei, eF), vc, s, P = _symbols()

    def gap(zs):
        zz = P["z_min"] + P["l_z"] * zs
        return (
            S.gap_reluctance(zz, P["R_g0"], P["dR_g0"], P["k1"], P["k2"])
            + P["Rg_offset"]
            + (zs - sp.Rational(1, 2)) * P["dRg_offset"]
        )

    Rg = gap(z)
    dRg_z = sp.diff(Rg, z)  # (6.4), (6.49)

    def dRg_fun(zs):
        return dRg_z.subs(z, zs)

    Rc = S.core_reluctance_fk(s * lam, P["R_c0"], P["lambda_sat"])  # (6.40)
    h = (Rg + Rc) * lam + ei  # (6.2)

    def f_v(zs, vs, lm, ef):  # (6.3), (6.38)
        return (S.passive_force(zs, vs, P["k_sp"], P["z_sp"], P["c_f"]) + S.magnetic_force(dRg_fun(zs), lm) + ef) / P[
            "m_mov"
        ]

    Ts = P["Ts"]
    v_prev = (z - zp) / Ts  # (6.11)
    f_lam = lam + Ts * (vc - P["R"] * h)  # (6.13), sign of (2.1)
    f = {}
    for variant in VARIANTS:
        ef = sp.S.Zero if variant == "no_ef" else eF
        cases = {}
        for case in CASES:
            if variant == "no_ef":  # (6.43)
                fz = {"lower": sp.S.Zero, "motion": 2 * z - zp + Ts**2 * f_v(z, v_prev, lam, 0), "upper": sp.S.One}[
                    case
                ]
            else:  # (6.10)
                fz = {
                    "lower": Ts**2 * f_v(sp.S.Zero, 0, lam, ef),
                    "motion": 2 * z - zp + Ts**2 * f_v(z, v_prev, lam, ef),
                    "upper": 1 + Ts**2 * f_v(sp.S.One, 0, lam, ef),
                }[case]
            fei = sp.S.Zero if variant == "no_ei" else ei  # (6.14), (6.41)
            fef = sp.S.Zero if variant == "no_ef" else eF  # (6.14), (6.42)
            cases[case] = [fz, z, f_lam, fei, fef]  # (6.7), (6.12)
        f[variant] = cases
    return dict(x=(z, zp, lam, ei, eF), vc=vc, s=s, p=P, Rg=Rg, dRg=dRg_fun(z), Rc=Rc, h=h, f_v=f_v, f=f)


def derive():
    """Jacobians F = ∂f/∂x (6.21) of every variant and case, and H = ∂h#/∂x (6.24).

    Returns
    -------
    dict
        The model of :func:`model` plus ``F[variant][case]`` (5 × 5 nested lists) and ``H`` (5).
    """
    M = model()
    x = M["x"]
    F = {v: {c: [[sp.diff(fi, xj) for xj in x] for fi in M["f"][v][c]] for c in CASES} for v in VARIANTS}
    H = [sp.diff(M["h"], xj) for xj in x]
    return dict(M, F=F, H=H)


# ------------------------------------------------------------------------------- code printing
_HEADER = '''"""GENERATED by softlanding.estimation._model_sym -- do not edit by hand.

Regenerate with ``python -m softlanding.estimation._model_sym``. Scalar numba code of the discrete
estimation model of Chapter 6: the transition f (6.7), (6.10)-(6.14), (6.41)-(6.43) with its
Jacobian F (6.21), and the current output h# (6.2) with its gradient H (6.24); see the generating
module for the derivation. State x = (z#, z#_prev, lambda, e_iota, e_F); ``p`` is the parameter
vector in the order of ``PARAMETER_NAMES``; ``slam`` = sign of lambda (+1.0 or -1.0).
"""

import math

from numba import njit

PARAMETER_NAMES = {names!r}

# fast-math flags that keep IEEE semantics for NaN/inf (as softlanding.sim.kernel)
_FM = {{"contract", "arcp", "reassoc", "nsz"}}
'''


def _printer():
    from sympy.printing.pycode import PythonCodePrinter

    return PythonCodePrinter({"fully_qualified_modules": True, "standard": "python3"})


def _function_source(name, exprs, jac, doc):
    """Source of one njit function writing f (or h) to ``out`` and its Jacobian to ``J``."""
    pr = _printer()
    flat = [sp.sympify(e) for e in exprs] + [
        sp.sympify(e) for row in jac for e in (row if isinstance(row, list) else [row])
    ]
    reps, reduced = sp.cse(flat, symbols=sp.numbered_symbols("_t"), optimizations="basic")
    lines = [
        '@njit(cache=True, error_model="numpy", fastmath=_FM)',
        f"def {name}(z, zp, lam, ei, eF, vc, slam, p, out, J):",
        f'    """{doc}"""',
    ]
    for j, nm in enumerate(PARAMETER_NAMES):
        lines.append(f"    {nm} = p[{j}]")
    for sym, e in reps:
        lines.append(f"    {sym} = {pr.doprint(e)}")
    n = len(exprs)
    for k in range(n):
        lines.append(f"    out[{k}] = {pr.doprint(reduced[k])}")
    rest = reduced[n:]
    if len(rest) == 25:
        for i in range(5):
            for j in range(5):
                lines.append(f"    J[{i}, {j}] = {pr.doprint(rest[5 * i + j])}")
    else:
        for j, e in enumerate(rest):
            lines.append(f"    J[{j}] = {pr.doprint(e)}")
    return "\n".join(lines) + "\n"


def generate_source() -> str:
    """Return the text of the generated module (deterministic for a given sympy version)."""
    D = derive()
    parts = [_HEADER.format(names=PARAMETER_NAMES)]
    for v in VARIANTS:
        for c in CASES:
            q = CASES.index(c) + 1
            parts.append(
                _function_source(
                    f"transition_{v}_{c}",
                    D["f"][v][c],
                    D["F"][v][c],
                    f"Transition f (q = {q}, {c}) of the {v} model and its Jacobian F (5 x 5, row-major) "
                    f"at x_(k-1); vc = v_coil,k.",
                )
            )
    parts.append(
        _function_source(
            "current_output",
            [D["h"]],
            D["H"],
            "Current output h# (6.2) at x_k and its gradient (6.24) (5 entries); vc is unused.",
        )
    )
    return "\n\n".join(parts)


def write_generated(path: Path | None = None) -> Path:
    """Write :func:`generate_source` to the generated module (or ``path``)."""
    path = GENERATED_PATH if path is None else Path(path)
    path.write_text(generate_source())
    return path


if __name__ == "__main__":  # pragma: no cover - development tool
    out = write_generated(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
    print(f"wrote {out}")
