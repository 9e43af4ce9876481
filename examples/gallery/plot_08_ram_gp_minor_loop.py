"""
A RAM-GP minor loop
===================

RAM-GP, the generalized Preisach core (``docs/ram-gp.md``), remembers its history: a small
excursion of the current inside the major loop traces a closed minor loop instead of the
anhysteretic curve. The armature is held and the coil driven by the identification protocol, a
large and then a small sinusoid, with a Gaussian Preisach density.
"""

import softlanding as sl
from softlanding.identification import NO_NOISE, generate_core_record
from softlanding.plotting import subplots

valve = sl.preset("thesis-table-2.2")
record = generate_core_record(
    valve,
    "gp",
    preisach="synthetic-valve-gaussian",
    amplitudes=(9.0, 2.5),
    periods=1,
    sampling_rate=20e3,
    noise=NO_NOISE,
)
current, flux = record.truth["current"], record.truth["flux"]
half = current.size // 2  # the two sinusoids last equally long (one period each)

fig, ax = subplots(figsize=(6, 4.5))
for (start, stop), amplitude in zip([(0, half), (half, current.size)], (9.0, 2.5)):
    ax.plot(current[start:stop], 1e6 * flux[start:stop], label=f"{amplitude:g} V sinusoid")
ax.set_xlabel("current ι [A]")
ax.set_ylabel("flux φ [µWb]")
ax.set_title("RAM-GP: major and minor loop (held armature)")
ax.legend()
fig.tight_layout()
