"""Values published in the thesis, in one table: what the reproduction compares against.

They are anchors for the studies of :mod:`softlanding.thesis` and its report (each comparison shows
the value obtained beside the published one, with the tolerance), never inputs of a computation.
Section and table numbers refer to E. Moya-Lasheras, PhD thesis, University of Zaragoza (full
citation in ``docs/index.md``); the corrections applied to the thesis' equations are listed in
``docs/thesis-corrections.md``.
"""

from __future__ import annotations

__all__ = [
    "THESIS_C1",
    "THESIS_EXPERIMENT_IMPROVEMENT",
    "THESIS_REDUCED_DIM",
    "THESIS_REMOVAL_ORDER",
    "THESIS_TABLE_2_5",
    "THESIS_TABLE_3_3",
    "THESIS_TIMING_MS",
    "THESIS_UNCONTROLLED",
    "THESIS_U_MAX_REQUIRED",
]

#: Table 2.5: weighted NRMSE [%] of each model over the hysteresis records (current, flux columns).
THESIS_TABLE_2_5 = {"fk": (9.536, 11.752), "ja": (2.055, 3.218), "gp": (2.671, 2.104)}

#: Section 2.6: mean computation time of one simulated commutation per model [ms] (the thesis'
#: MATLAB implementation on its machine; the reproduction reports its own times beside them).
THESIS_TIMING_MS = {"fk": 14.37, "ja": 26.06, "gp": 209.37}

#: Appendix C.1: the variables removed by Algorithm 4.4, in the thesis' order.
THESIS_REMOVAL_ORDER = ("R_c0", "k_eddy", "k_sp_r")

#: Appendix C.1: the first replacement vectors χ_\7 ((C.1) making, (C.2) breaking) [mA].
THESIS_C1 = {"making": (108, 31, 25, 23, 26, -111, 0, 106, -7), "breaking": (43, 103, 23, 29, -15, -115, 0, 81, -22)}

#: Appendix C.1: the replacement vectors of the three passes of Algorithm 4.4 [×1e-3], in the decision
#: vector of each pass: χ_\7 ((C.1)/(C.2)), χ_\8 ((C.3) making, (C.4) breaking), χ_\3 ((C.5), (C.6)).
THESIS_REPLACEMENT_VECTORS = {
    "making": (THESIS_C1["making"], (-173, -34, -49, -56, -246, -144, 41, 0), (-273, -7, 0, 576, 177, -210, 147)),
    "breaking": (THESIS_C1["breaking"], (-169, -366, -14, -255, -184, -249, 11, 0), (52, -226, 0, 473, 39, -211, 141)),
}

#: Table 3.3: expected contact velocity [m/s], expected bounced acceleration [m/s²] and energy [J]
#: of the EOS and POS trajectories, per operation.
THESIS_TABLE_3_3 = {
    "making": {"eos": (0.0989, 353.6439, 0.0467), "pos": (0.0463, 75.1087, 0.0524)},
    "breaking": {"eos": (0.1183, 516.0612, 0.0298), "pos": (0.0470, 78.4155, 0.0355)},
}

#: Section 4.5.1: dimension d of the current parametrization after the dimension reduction.
THESIS_REDUCED_DIM = 6

#: Section 4.5.4: average improvement of the normalized making cost over the uncontrolled case after
#: 25 and 200 iterations, measured on five real valves (ten sessions each).
THESIS_EXPERIMENT_IMPROVEMENT = {25: {"ps": 0.13, "nm": 0.15, "bo": 0.25}, 200: {"ps": 0.35, "nm": 0.44, "bo": 0.64}}

#: Section 5.3.1: voltage bound required by the sliding-mode controller for two strokes [V].
THESIS_U_MAX_REQUIRED = {4e-3: 45.56, 5e-3: 35.82}

#: Section 5.3.2: contact velocity of the uncontrolled 50 V / 0 V commutations [m/s].
THESIS_UNCONTROLLED = {"making": -1.572, "breaking": 0.873}

#: Table 6.2: the core constants of (6.40) fitted to the Section 6.4.1 reference, R_c0# [1/H] and λ_sat [Wb].
THESIS_TABLE_6_2_CORE = {"R_c0": 1.75, "lambda_sat": 0.0238}
