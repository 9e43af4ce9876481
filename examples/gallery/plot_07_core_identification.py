"""
Identification of a core loop
=============================

The core of the Chapter 2 valve is identified as in Section 2.5.2: the armature is held, a slow
sinusoidal voltage of growing amplitude drives the coil, the flux is estimated from voltage and
current (the flux-linkage balance), and the RAM-FK saturation constants are fitted to the loop.
The record is simulated here with RAM-JA and a probe chain with noise, so the fitted (hysteresis-
free) model cannot follow the loop exactly; its weighted error is in the panel's title.
"""

import softlanding as sl
from softlanding.identification import estimate_flux, fit_core, generate_core_record
from softlanding.plotting import plot_hysteresis_loops

valve = sl.preset("thesis-table-2.2")
record = generate_core_record(valve, "ja", amplitudes=(2.0, 6.0), periods=2, sampling_rate=20e3)
flux = estimate_flux(record, N=valve.N)
fit = fit_core(record, valve, "fk", flux=flux, n_starts=1)
print({name: f"{value:.4g}" for name, value in fit.parameters.items()})

fig = plot_hysteresis_loops(
    {"fk": fit}, {"fk": fit.loop(record, valve, flux=flux)}, title="RAM-FK fitted to a simulated RAM-JA record"
)
