"""The lab's gap-reluctance table (what a FEM run or a measurement would give): R_g and R_g' of
the true valve, (2.30)-(2.32), on 0 .. 1.5 z_max with 0.05 % relative noise.

    python examples/lab_valve/measure_gap.py gap.csv
"""

import sys
from pathlib import Path

import numpy as np

from softlanding.identification.gap import gap_model
from softlanding.identification.synthetic import GapTable, write_gap_table_csv
from softlanding.model import load_actuator

TRUE = load_actuator(str(Path(__file__).with_name("true_valve.toml")))


def main(out: str, seed: int = 0, relative_noise: float = 5e-4) -> None:
    z = np.linspace(0.0, 1.5 * TRUE.z_max, 31)
    R, dR = gap_model(z, TRUE.R_g0, TRUE.dR_g0, TRUE.k1, TRUE.k2)
    rng = np.random.default_rng(seed)
    R = R * (1 + relative_noise * rng.standard_normal(z.size))
    dR = dR * (1 + relative_noise * rng.standard_normal(z.size))
    write_gap_table_csv(
        out,
        GapTable(
            z,
            R,
            dR,
            {"description": "lab valve gap table (synthetic FEM)", "relative_noise": relative_noise, "seed": seed},
        ),
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "gap.csv")
