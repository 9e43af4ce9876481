"""One perturbation model of the packed parameters: deviates in, perturbed parameter rows out.

Every perturbed study of the thesis changes some entries of the packed parameter vector
(:mod:`softlanding.sim.layout`) by an affine map of random deviates ε, one deviate per entry:

* absolute entries ``p_j = mean_j + ε_j sd_j``;
* relative entries ``p_j = mean_j (1 + rel_j ε_j)``.

:class:`Perturbation` holds such a map and checks that every row it makes is physical (parameters
that are positive in the nominal set stay positive, z_min < z_max), raising a
:class:`~softlanding.errors.ParameterError` that names the draw and the fix, never clipping. The
studies are constructors of it:

* :func:`unit_to_unit` — Monte Carlo studies, (3.64)-(3.67): z_min, z_max with the absolute
  standard deviation (z_max − z_min) σ_p (3.65), the other entries of (3.64) with p_nom σ_p (3.66),
  the coil resistance relative, α_R σ_T (3.67);
* :func:`unit_means` and :func:`cycle_to_cycle` — run-to-run simulations: the unit's mean
  p̄ = p_nom + (2u − 1) half-width with u uniform on [0, 1) (4.74)-(4.75), then p^j ~ N(p̄, sd)
  with sd = σ_p |p_nom|, σ_p (z_max − z_min) for the stops (4.72)-(4.73);
* :func:`stop_noise` — Appendix B: white noise of standard deviation σ_z [m] on z_min and z_max (B.7);
* :func:`relative` — every listed entry times 1 + σ ε (parallel batches,
  :func:`softlanding.sim.batch.perturbed_parameters`).

The random streams stay with the callers (each study seeds its own deviates); this module is
deterministic, so a study's rows are reproducible bit for bit from its deviates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from . import layout as L

#: The perturbed parameter vector p of (3.64) and of the run-to-run simulations (4.71), in the
#: order of the deviates.
PERTURBED_PARAMETERS = ("z_min", "z_max", "k_sp", "z_sp", "c_f", "N", "R_c0", "phi_sat", "k_eddy", "m_mov")


@dataclass(frozen=True, eq=False)
class Perturbation:
    """Affine map from deviates to perturbed packed parameter rows (see the module docstring).

    Attributes
    ----------
    base : ndarray (N_PARAMS)
        Packed nominal row; the entries not listed in ``columns`` are copied unchanged.
    columns : tuple of int
        Packed indices (``layout.P_*``) perturbed, in the order of the deviates.
    mean : ndarray
        Centre of each listed entry (the nominal value, or a unit's mean).
    spread : ndarray
        Standard deviation of an absolute entry (its unit), relative standard deviation of a
        relative one.
    relative : ndarray of bool
        Which entries are relative.
    """

    base: np.ndarray
    columns: tuple
    mean: np.ndarray
    spread: np.ndarray
    relative: np.ndarray

    def __post_init__(self):
        n = len(self.columns)
        if len(set(self.columns)) != n:
            raise ParameterError("a perturbation lists a parameter twice; give each parameter once")
        for name in ("mean", "spread", "relative"):
            if np.shape(getattr(self, name)) != (n,):
                raise ParameterError(f"perturbation {name} must have one entry per perturbed parameter ({n})")

    def rows(
        self, eps, *, mean=None, draw: str = "draw {}", fix: str = "use smaller standard deviations"
    ) -> np.ndarray:
        """Perturbed packed rows, one per row of the deviates ``eps`` (n × len(columns), or one vector).

        ``mean`` (n × len(columns)), if given, replaces :attr:`mean` row by row: the rows of several
        perturbations that differ only in their centre (the units of a run-to-run study) at once.
        Raises :class:`~softlanding.errors.ParameterError` for the first row that is not physical,
        naming it as ``draw.format(row index)`` and proposing ``fix``.
        """
        e = np.asarray(eps, dtype=float)
        single = e.ndim == 1
        e = np.atleast_2d(e)
        if e.shape[1] != len(self.columns):
            raise ParameterError(
                f"eps must hold {len(self.columns)} deviates per row, one per perturbed parameter (got {e.shape[1]})"
            )
        m = self.mean
        if mean is not None:
            m = np.asarray(mean, dtype=float)
            if m.shape != e.shape:
                raise ParameterError(f"mean must have one row of {len(self.columns)} centres per row of eps {e.shape}")
        P = np.tile(self.base, (e.shape[0], 1))
        cols = np.asarray(self.columns, dtype=np.int64)
        ab = ~self.relative
        if ab.any():
            P[:, cols[ab]] = m[..., ab] + e[:, ab] * self.spread[ab]
        if self.relative.any():
            rel = self.relative
            P[:, cols[rel]] = m[..., rel] * (1.0 + self.spread[rel] * e[:, rel])
        self.check(P, draw=draw, fix=fix)
        return P[0] if single else P

    def check(self, P, *, draw: str = "draw {}", fix: str = "use smaller standard deviations") -> None:
        """Raise for the first row of ``P`` with a non-positive entry that is positive nominally (among
        the perturbed ones) or with z_min >= z_max."""
        P = np.atleast_2d(P)
        positive = [c for c in self.columns if self.base[c] > 0]  # entries that are nominally 0 stay 0
        bad_sign = ~np.all(P[:, positive] > 0, axis=1)
        bad_stops = P[:, L.P_ZMIN] >= P[:, L.P_ZMAX]
        bad = np.flatnonzero(bad_sign | bad_stops)
        if bad.size:
            i = int(bad[0])
            if bad_sign[i]:
                j = next(c for c in positive if not P[i, c] > 0)
                reason = f"{L.PARAMETER_NAMES[j]} = {P[i, j]:g} <= 0"
            else:
                reason = f"z_min = {P[i, L.P_ZMIN]:g} m >= z_max = {P[i, L.P_ZMAX]:g} m"
            raise ParameterError(f"perturbed {draw.format(i)} is not physical ({reason}); {fix}")


def _columns(names) -> tuple:
    unknown = [n for n in names if n not in L.PARAMETER_INDEX]
    if unknown:
        raise ParameterError(f"{unknown[0]}: not a packed parameter; use one of {', '.join(L.PARAMETER_NAMES)}")
    return tuple(L.PARAMETER_INDEX[n] for n in names)


def unit_to_unit(
    base: np.ndarray,
    stroke: float,
    *,
    sigma_p: float,
    sigma_temperature: float = 0.0,
    alpha_R: float = 0.004,
    core_perturbed: bool = True,
) -> Perturbation:
    """Unit-to-unit variation of the Monte Carlo studies, (3.64)-(3.67).

    Deviates: one per entry of :data:`PERTURBED_PARAMETERS`, then one for R. ``base`` is the packed
    nominal row, ``stroke`` = z_max − z_min [m] of the nominal actuator; z_min and z_max get the
    standard deviation stroke·σ_p (3.65), the other entries p_nom σ_p (3.66) (R_c0 and φ_sat only
    when ``core_perturbed``: they are not parameters of RAM-JA), and R the relative standard
    deviation α_R σ_T (3.67).
    """
    cols = _columns(PERTURBED_PARAMETERS)
    nom = base[list(cols)]
    sd = nom * sigma_p
    sd[0] = sd[1] = stroke * sigma_p  # (3.65)
    if not core_perturbed:
        sd[6] = sd[7] = 0.0
    return Perturbation(
        base,
        cols + (L.P_R,),
        np.append(nom, base[L.P_R]),
        np.append(sd, alpha_R * sigma_temperature),
        np.append(np.zeros(len(cols), dtype=bool), True),
    )


def unit_means(base: np.ndarray, stroke: float, unit_spread: float) -> Perturbation:
    """A unit's means p̄ of the run-to-run simulations, (4.74)-(4.75): p̄ = p_nom + (2u − 1) h, with
    deviates 2u − 1 (u uniform on [0, 1)), half-widths h = spread |p_nom| and spread·stroke for
    z_min and z_max (4.74). Entries of :data:`PERTURBED_PARAMETERS`."""
    cols = _columns(PERTURBED_PARAMETERS)
    nom = base[list(cols)]
    half = unit_spread * np.abs(nom)
    half[0] = half[1] = unit_spread * stroke  # (4.74)
    return Perturbation(base, cols, nom, half, np.zeros(len(cols), dtype=bool))


def cycle_to_cycle(base: np.ndarray, mean: np.ndarray, stroke: float, sigma_p: float) -> Perturbation:
    """Cycle-to-cycle variation of the run-to-run simulations, (4.72)-(4.73): p^j ~ N(p̄, sd²) around
    the unit's means ``mean`` (entries of :data:`PERTURBED_PARAMETERS`), sd = σ_p |p_nom| and
    σ_p·stroke for z_min and z_max (4.72)."""
    cols = _columns(PERTURBED_PARAMETERS)
    sd = sigma_p * np.abs(base[list(cols)])
    sd[0] = sd[1] = sigma_p * stroke  # (4.72)
    return Perturbation(base, cols, np.asarray(mean, dtype=float), sd, np.zeros(len(cols), dtype=bool))


def stop_noise(base: np.ndarray, sigma_z: float) -> Perturbation:
    """Appendix B: white noise of standard deviation σ_z [m] on z_min and z_max around their nominal
    values, (B.7); deviates for z_min, z_max."""
    cols = _columns(("z_min", "z_max"))
    return Perturbation(base, cols, base[list(cols)], np.full(2, float(sigma_z)), np.zeros(2, dtype=bool))


def relative(base: np.ndarray, names, rel_sigma: float) -> Perturbation:
    """Every entry ``names`` of ``base`` times 1 + σ ε (deviates in the order of ``names``)."""
    if not (math.isfinite(rel_sigma) and rel_sigma >= 0):
        raise ParameterError(f"rel_sigma = {rel_sigma!r}: give a non-negative relative standard deviation")
    cols = _columns(names)
    return Perturbation(
        base, cols, base[list(cols)], np.full(len(cols), float(rel_sigma)), np.ones(len(cols), dtype=bool)
    )
