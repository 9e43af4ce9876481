"""Three-model timing of the Fig. 2.10 four-pulse simulation (Section 2.5.3), in one run.

    python benchmarks/bench_models.py [--repeat 50] [--interpreted-repeat 10] [--json]

RAM-FK, RAM-JA and RAM-GP on the one compiled integrator (sim/kernel.py), thesis-table-2.2
valve, rtol 1e-8, 100 ms; and the same three models on the obvious alternative, scipy's solve_ivp RK45
with a Python right-hand side (sim/reference.py) at MATLAB ode45's default tolerances, the setting in
which the thesis reports 14.37, 26.06 and 209.37 ms. Ratios compiled / scipy are printed per model.
RAM-GP runs twice: RAM-GP's closed-form Lorentzian, and "GP-quad", the coercive-interaction core whose
branch integrals are evaluated by quadrature at every right-hand side (the thesis' GPM "requires numerical
integration in each time step").
"""

import argparse
import json

from softlanding.thesis.chapter2 import four_pulse_timing


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--interpreted-repeat", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    out = four_pulse_timing(repeat=a.repeat, interpreted_repeat=a.interpreted_repeat)
    if a.json:
        print(json.dumps(out, indent=2))
        return
    models = ("fk", "ja", "gp", "gp_quadrature")

    def label(m):
        return "RAM-GP-quad" if m == "gp_quadrature" else f"RAM-{m.upper()}"

    for m in models:
        r = out[m]
        print(
            f"{label(m)}: {r['median_ms']:.3f} ms per run ({r['rhs_evaluations']} RHS, {r['contacts']} contacts); "
            f"thesis MATLAB {r['thesis_matlab_ms']} ms"
        )
    print(
        f"GP/JA = {out['ratio_gp_over_ja']:.2f}, GP-quad/JA = {out['ratio_gp_quadrature_over_ja']:.2f}, "
        f"JA/FK = {out['ratio_ja_over_fk']:.2f}"
    )
    it = out.get("interpreted")
    if it:
        print(f"scipy reference path ({it['settings']}):")
        for m in models:
            r = it[m]
            print(
                f"{label(m)}: {r['median_ms']:.1f} ms per run ({r['rhs_evaluations']} RHS, {r['contacts']} "
                f"contacts); compiled is {r['median_ms'] / out[m]['median_ms']:.0f}x faster"
            )
        print(
            f"GP/JA = {it['ratio_gp_over_ja']:.2f}, GP-quad/JA = {it['ratio_gp_quadrature_over_ja']:.2f}, "
            f"JA/FK = {it['ratio_ja_over_fk']:.2f}"
        )


if __name__ == "__main__":
    main()
