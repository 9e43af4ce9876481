"""Fill the datasheet part of an actuator template, as one would in an editor.

    python examples/lab_valve/datasheet.py my-valve.toml

The values are what the lab knows without identification: weighed mass, the spring maker's
stiffness, the drawing's stroke, the coil's turns and measured resistance, a guess of the damping
and of the eddy-current coefficient, and the driver's supply range. They differ from the true
valve (true_valve.toml) by a few per cent, as a datasheet does.
"""

import re
import sys
from pathlib import Path

DATASHEET = {
    "m_mov": 2.1e-3,  # kg, weighed with the spring seat (true 2.2e-3)
    "k_sp": 85.0,  # N/m, spring maker's nominal (true 90)
    "z_sp": 1.5e-2,  # m, spring rest position from the drawing
    "c_f": 1.0,  # N s/m, a guess (true 1.1)
    "z_min": 3.0e-4,  # m, residual gap of the drawing
    "z_max": 1.2e-3,  # m, stroke stop of the drawing
    "R": 36.5,  # Ohm, measured at room temperature (true 36)
    "N": 1000,  # turns, coil maker
    "k_eddy": 1000.0,  # 1/Ohm, a guess from a similar valve (true 1200)
    "u_min": -40.0,  # V, driver
    "u_max": 40.0,  # V, driver
}


def main(path: str) -> None:
    p = Path(path)
    text = p.read_text()
    for key, value in DATASHEET.items():
        text, n = re.subn(rf"^#{key} =.*$", f"{key} = {value!r}", text, count=1, flags=re.MULTILINE)
        if n != 1:
            raise SystemExit(f"{path}: no template line '#{key} =' (already filled?)")
    p.write_text(text)
    print(f"filled {', '.join(DATASHEET)} in {path}")


if __name__ == "__main__":
    main(sys.argv[1])
