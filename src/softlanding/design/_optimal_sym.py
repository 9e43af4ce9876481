"""Symbolic derivation of the optimal-control equations of Chapter 3 (sympy, development time).

This module writes the Hamiltonian (3.5) of the soft-landing problem for the RAM-FK solenoid
valve (3.40)-(3.41) with voltage input, differentiates it with sympy and prints the result as
plain numpy code into :mod:`softlanding.design._optimal_generated`. The generated module is part
of the source tree, so importing :mod:`softlanding.design.optimal` never imports sympy; the test
suite regenerates the code and checks that the stored file is up to date
(``python -m softlanding.design._optimal_sym`` rewrites it).

State ``x = (z, v, φ)``, costate ``β = (β1, β2, β3)``, input ``u`` (coil voltage):

* dynamics (3.40a)-(3.40b), gap reluctance and core reluctance (3.41) (the core term uses |φ|,
  so the model is even in φ as (2.37)), built from the model equations of
  :mod:`softlanding.model.symbolic`;
* running cost (3.10) ``V = w_E u² + V1 + V2 + V3`` with

  - V1 (3.26): ``w1/P v² ρ(z)``, ρ the normal contact-position density (3.56)-(3.57);
  - V2 (3.37b): ``−w2/P v a_b,sat ρ(z)`` with the bounced acceleration (3.27) at the worst-case
    bounced velocity v_b = 0 ((3.28)-(3.29) with f_v decreasing in v, γ = 0) and the saturation
    (3.30) replaced by the smooth ``a_b,sat = (a_b − s sqrt(a_b² + ε_a²)) / 2``, where
    ``s = sgn(V_c)`` (−1 making, +1 breaking): it keeps the take-off part of a_b and tends to
    (3.30) as ε_a → 0;
  - V3 (3.38)-(3.39): ``w3 (dh#/dt)²`` with the auxiliary current output (3.43)
    ``h# = (R_g + R_c) φ / N`` (eddy currents neglected in h# only);
  - ``w_E u²``: the energy-optimal cost (3.61) of EOS (``w_E = 1, w1 = w2 = w3 = 0``);
    POS uses ``w_E = 0``;

* Hamiltonian (3.5) ``H = V + β·f``; costate equations (3.7a) ``β̇ = −∂H/∂x`` (partial
  derivative at fixed u); unconstrained minimizer u# (3.53) from the affine equation
  ``∂H/∂u = 0``; its Jacobian with respect to the state and costate.

The generated functions take the mesh arrays ``z, v, phi, b1, b2, b3`` (any common shape), the
input ``u`` where needed, and the parameter vector of :data:`PARAMETER_NAMES`.
"""

from __future__ import annotations

import sys
from pathlib import Path

import sympy as sp

from ..model import symbolic as S

#: Order of the parameter vector passed to the generated functions.
PARAMETER_NAMES = (
    "m_mov",
    "k_sp",
    "z_sp",
    "c_f",
    "R",
    "N",
    "k_eddy",
    "R_g0",
    "dR_g0",
    "k1",
    "k2",
    "R_c0",
    "phi_sat",
    # cost (3.10): energy weight, w1, w2, w3, contact density (3.57), P(t0 <= Tc <= tf),
    # direction s = sgn(V_c), smoothing of (3.30)
    "w_energy",
    "w1",
    "w2",
    "w3",
    "sigma_z",
    "mu_z",
    "p_contact",
    "direction",
    "eps_acc",
)

STATE_NAMES = ("z", "v", "phi")
COSTATE_NAMES = ("b1", "b2", "b3")

GENERATED_PATH = Path(__file__).with_name("_optimal_generated.py")


def _symbols():
    x = sp.symbols("z v phi", real=True)
    b = sp.symbols("b1 b2 b3", real=True)
    u = sp.Symbol("u", real=True)
    p = sp.symbols(" ".join(PARAMETER_NAMES), real=True)
    return x, b, u, dict(zip(PARAMETER_NAMES, p))


def model():
    """Return the symbolic model as a dict of sympy expressions and symbols.

    Keys: ``x``, ``b``, ``u``, ``p`` (symbols); ``f`` (3.40) dynamics; ``Rg``, ``dRg``, ``Rc``;
    ``a_b`` (3.27), ``a_b_sat`` (smooth (3.30)), ``rho`` (3.57), ``h`` (3.43), ``h_dot``
    (3.39); ``V1`` (3.26), ``V2`` (3.37b), ``V3`` (3.38), ``V`` (total running cost), ``H``
    (3.5); ``current`` (3.44).
    """
    (z, v, phi), (b1, b2, b3), u, P = _symbols()
    Rg = S.gap_reluctance(z, P["R_g0"], P["dR_g0"], P["k1"], P["k2"])  # (3.41), (2.30)
    dRg = sp.diff(Rg, z)
    Rc = S.core_reluctance_fk(sp.Abs(phi), P["R_c0"], P["phi_sat"])  # (3.41), (2.37)
    mmf = (Rg + Rc) * phi  # (2.12)
    f_v = (S.passive_force(z, v, P["k_sp"], P["z_sp"], P["c_f"]) + S.magnetic_force(dRg, phi)) / P["m_mov"]  # (3.40a)
    f_phi = S.flux_rate(u, mmf, P["R"], P["N"], P["k_eddy"])  # (3.40b)
    f = [v, f_v, f_phi]  # (3.1)
    a_b = f_v.subs(v, 0)  # (3.27) with the worst-case bounced velocity v_b = 0, (3.28)-(3.29)
    s = P["direction"]
    a_b_sat = (a_b - s * sp.sqrt(a_b**2 + P["eps_acc"] ** 2)) / 2  # smooth (3.30)
    sig, mu = P["sigma_z"], P["mu_z"]
    rho = sp.exp(-((z - mu) ** 2) / (2 * sig**2)) / (sig * sp.sqrt(2 * sp.pi))  # (3.57)
    h = mmf / P["N"]  # (3.43)
    h_dot = sp.diff(h, z) * v + sp.diff(h, phi) * f_phi  # (3.39)
    V1 = P["w1"] / P["p_contact"] * v**2 * rho  # (3.26)
    V2 = -P["w2"] / P["p_contact"] * v * a_b_sat * rho  # (3.37b)
    V3 = P["w3"] * h_dot**2  # (3.38)
    V = P["w_energy"] * u**2 + V1 + V2 + V3  # (3.10), (3.61)
    H = V + b1 * f[0] + b2 * f[1] + b3 * f[2]  # (3.5)
    current = S.coil_current(u, mmf, P["R"], P["N"], P["k_eddy"])  # (3.44)
    return dict(
        x=(z, v, phi),
        b=(b1, b2, b3),
        u=u,
        p=P,
        f=f,
        Rg=Rg,
        dRg=dRg,
        Rc=Rc,
        a_b=a_b,
        a_b_sat=a_b_sat,
        rho=rho,
        h=h,
        h_dot=h_dot,
        V1=V1,
        V2=V2,
        V3=V3,
        V=V,
        H=H,
        current=current,
    )


def _drop_dirac(expr):
    """Derivatives of |φ| give sign(φ); their derivatives give DiracDelta(φ), zero for φ ≠ 0."""
    return expr.replace(lambda e: isinstance(e, sp.DiracDelta), lambda e: sp.S.Zero)


def derive():
    """Derive the boundary-value-problem right-hand side and its Jacobians.

    Returns
    -------
    dict
        ``F`` (list of 6): ``[f(x, u), −∂H/∂x(x, β, u)]`` (3.7a); ``dF_dy`` (6×6) and ``dF_du``
        (6) at fixed u; ``u_sharp``: the root of the affine ``∂H/∂u = 0`` (3.53);
        ``du_sharp_dy`` (6); ``d2H_du2`` (the curvature, constant in u); plus the model.
    """
    M = model()
    x, b, u, H = M["x"], M["b"], M["u"], M["H"]
    y = list(x) + list(b)
    F = list(M["f"]) + [-sp.diff(H, xi) for xi in x]  # (3.7a)
    F = [_drop_dirac(e) for e in F]
    dF_dy = [[_drop_dirac(sp.diff(Fi, yj)) for yj in y] for Fi in F]
    dF_du = [_drop_dirac(sp.diff(Fi, u)) for Fi in F]
    dH_du = sp.diff(H, u)
    d2H_du2 = sp.diff(dH_du, u, 2)
    assert sp.simplify(d2H_du2) == 0, "dH/du must be affine in u (3.53)"
    c1 = sp.diff(dH_du, u)  # curvature ∂²H/∂u²
    c0 = dH_du.subs(u, 0)
    u_sharp = _drop_dirac(-c0 / c1)  # (3.53)
    du_sharp_dy = [_drop_dirac(sp.diff(u_sharp, yj)) for yj in y]
    return dict(
        M, F=F, dF_dy=dF_dy, dF_du=dF_du, u_sharp=u_sharp, du_sharp_dy=du_sharp_dy, d2H_du2=_drop_dirac(c1), y=y
    )


# ------------------------------------------------------------------------------- code printing
_HEADER = '''"""GENERATED by softlanding.design._optimal_sym -- do not edit by hand.

Generated with sympy {sympy_version}. Regenerate with ``python -m softlanding.design._optimal_sym``. Numpy code of the optimal-control
equations of Chapter 3 ((3.5), (3.7a), (3.26)-(3.44), (3.53)); see the generating module for the
derivation. Every function takes arrays of one common shape and the parameter vector ``p`` in the
order of ``PARAMETER_NAMES``.
"""

import numpy

PARAMETER_NAMES = {names!r}


def _unpack(p):
    return tuple(p)

'''


def _function_source(name, args, exprs, doc, shape_of):
    """Source of one numpy function returning ``numpy.array`` of ``exprs`` (broadcast)."""
    from sympy.printing.numpy import NumPyPrinter

    printer = NumPyPrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})
    flat = [sp.sympify(e) for e in exprs]
    reps, reduced = sp.cse(flat, symbols=sp.numbered_symbols("_x"), optimizations="basic")
    lines = [f"def {name}({', '.join(args)}, p):", f'    """{doc}"""']
    lines.append(f"    ({', '.join(PARAMETER_NAMES)},) = _unpack(p)")
    for sym, e in reps:
        lines.append(f"    {sym} = {printer.doprint(e)}")
    lines.append(f"    _shape = numpy.broadcast({shape_of}).shape")
    lines.append(f"    _out = numpy.empty(({len(reduced)},) + _shape)")
    for k, e in enumerate(reduced):
        lines.append(f"    _out[{k}] = {printer.doprint(e)}")
    lines.append("    return _out")
    return "\n".join(lines) + "\n"


def generate_source() -> str:
    """Return the text of the generated module (deterministic for a given sympy version)."""
    D = derive()
    xs = ["z", "v", "phi"]
    ys = xs + ["b1", "b2", "b3"]
    shape = "z, v, phi, b1, b2, b3"
    parts = [_HEADER.format(names=PARAMETER_NAMES, sympy_version=sp.__version__)]
    parts.append(
        _function_source(
            "rhs",
            ys + ["u"],
            D["F"],
            "BVP right-hand side (3.7a): (dz/dt, dv/dt, dphi/dt, db1/dt, db2/dt, db3/dt) at input u.",
            shape,
        )
    )
    flatJ = [e for row in D["dF_dy"] for e in row]
    parts.append(
        _function_source(
            "rhs_jacobian",
            ys + ["u"],
            flatJ + list(D["dF_du"]),
            "Partial derivatives of rhs at fixed u: 36 entries of dF/dy (row-major), then 6 of dF/du.",
            shape,
        )
    )
    parts.append(
        _function_source(
            "u_sharp",
            ys,
            [D["u_sharp"]] + list(D["du_sharp_dy"]) + [D["d2H_du2"]],
            "Unconstrained minimizer u# of H (3.53), its 6 partial derivatives, and d2H/du2.",
            shape,
        )
    )
    parts.append(
        _function_source(
            "cost_terms",
            xs + ["u"],
            [
                D["V1"],
                D["V2"],
                D["V3"],
                D["a_b"],
                D["a_b_sat"],
                D["rho"],
                D["h"],
                D["h_dot"],
                D["current"],
                D["f"][1],
                D["f"][2],
            ],
            "Running costs V1 (3.26), V2 (3.37b), V3 (3.38); a_b (3.27), smooth a_b,sat (3.30), "
            "rho (3.57), h# (3.43), dh#/dt (3.39), current (3.44), dv/dt (3.40a), dphi/dt (3.40b).",
            "z, v, phi",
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
