"""Three-model timing of the Fig. 2.10 four-pulse simulation (Section 2.5.3), in one run.

    python benchmarks/bench_models.py [--repeat 50] [--json]

RAM-FK and RAM-JA on the compiled kernel (sim/kernel.py), RAM-GP on sim/kernel_gp.py, thesis-table-2.2
valve, rtol 1e-8, 100 ms; the thesis reports 14.37, 26.06 and 209.37 ms with MATLAB ode45.
"""

import argparse
import json

from softlanding.studies.chapter2 import four_pulse_timing


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    out = four_pulse_timing(repeat=a.repeat)
    if a.json:
        print(json.dumps(out, indent=2))
        return
    for m in ("fk", "ja", "gp"):
        r = out[m]
        print(f"RAM-{m.upper()}: {r['median_ms']:.3f} ms per run ({r['rhs_evaluations']} RHS, {r['contacts']} contacts); "
              f"thesis MATLAB {r['thesis_matlab_ms']} ms")
    print(f"GP/JA = {out['ratio_gp_over_ja']:.2f}, JA/FK = {out['ratio_ja_over_fk']:.2f}")


if __name__ == "__main__":
    main()
