"""
A bouncing making operation and its energy balance
==================================================

The Chapter 3 valve (Table 3.1) with a shorter stroke and a lively impact (coefficient of
restitution 0.5) is switched on with a 50 V step: the armature hits the lower stop, bounces and
lands. The compiled simulator integrates the hybrid automaton (``docs/automaton.md``); every joule
the coil delivers is accounted for by the resistive, eddy-current, damping and impact losses and
the changes of stored energy, to a relative residual of about 1e-9.
"""

import softlanding as sl
from softlanding.plotting import plot_simulation, subplots

valve = sl.preset("thesis-table-3.1").with_overrides(z_max=1.4e-3, gamma=0.5)
result = sl.simulate(valve, 50.0, operation="making", t_end=10e-3)
print("impact velocities [m/s]:", [round(c.velocity, 4) for c in result.contacts])
print("bounces:", result.bounces)

balance = result.energy_balance()
print(f"relative residual of the energy balance: {balance['relative_residual']:.1e}")

# %%
# The states (voltage, current, flux, position, velocity) with the impacts marked:
fig = plot_simulation([result], title="making, 50 V step, gamma = 0.5")

# %%
# Where the delivered energy went [mJ]:
terms = ["resistive", "eddy", "damping", "impact", "gap_field_change", "core_change", "kinetic_change", "spring_change"]
fig, ax = subplots(figsize=(7, 3.5))
ax.barh(terms, [1e3 * balance[t] for t in terms])
ax.axvline(0.0, color="k", lw=0.8)
ax.set_xlabel("energy [mJ]")
ax.set_title(
    f"terminal energy {1e3 * balance['terminal']:.2f} mJ, relative residual {balance['relative_residual']:.1e}"
)
fig.tight_layout()
