"""Search functions of the run-to-run control (SEARCH of Algorithm 4.1), one ask/tell interface.

* ``bo`` — :class:`BayesianSearch`, R2R-BO of Algorithm 4.2 (``preliminary=True``: Appendix B.2);
* ``ps`` — :class:`PatternSearch`, R2R-PS of Algorithm A.1;
* ``nm`` — :class:`NelderMeadSearch`, R2R-NM of Appendix A.2;
* ``baseline`` — :class:`OptunaSearch`, optuna's TPE sampler (optional extra ``r2r``);
* ``hybrid`` — :class:`HybridSearch`, R2R-BO then R2R-NM from BO's best point (Chapter 7);
* ``sens`` — :class:`SensitivitySearch`, R2R-NM on the input-sensitive subspace (arXiv:2311.03300);
* ``ac`` — :class:`AdaptiveCoordinateSearch`, one direction at a time on a Fisher-information
  basis, derivative-free or gradient steps (arXiv:2404.00036);
* ``adaptive`` — :class:`softlanding.control.search.adaptive.ModelAdaptiveSearch`, the feedforward's model
  parameters fitted to the records (recursive Gauss-Newton; needs a record-returning plant);
* ``ilc`` — :class:`softlanding.control.search.ilc.ILCSearch`, iterative learning control of the
  feedforward input from smoothed position estimates (bind it to an estimator).

``SENSITIVITY_SEARCHES`` take the sensitivity of the input function (``sensitivity=``).
"""

from __future__ import annotations

from .adaptive import FluxLinkageModel, ModelAdaptiveSearch
from .base import Search, SearchError
from .bayesian import BayesianSearch, merge_observations
from .hybrid import HybridSearch
from .nelder_mead import NelderMeadSearch, regular_simplex
from .pattern import PatternSearch, pattern_offsets
from .ilc import ILCInput, ILCSearch, ilc_contraction, ilc_update_matrix
from .sensitivity import AdaptiveCoordinateSearch, SensitivitySearch, fisher_basis

SEARCHES = ("bo", "nm", "ps", "baseline", "hybrid", "sens", "ac")
#: searches that learn from the records (the plant must return one; current input)
SEARCHES += ("adaptive", "ilc")

#: Searches that use the sensitivity of the input function to the decision vector.
SENSITIVITY_SEARCHES = ("sens", "ac")


def make_search(name: str, dim: int, lower, upper, *, horizon: int = 200, seed: int = 0, **options) -> Search:
    """Build a search by name (one of :data:`SEARCHES`) with its options.

    An unknown option is refused with a one-line :class:`SearchError` naming it."""
    _check_options(name, options)
    if name == "bo":
        return BayesianSearch(dim, lower, upper, horizon=horizon, seed=seed, **options)
    if name == "nm":
        return NelderMeadSearch(dim, lower, upper, horizon=horizon, seed=seed, **options)
    if name == "ps":
        return PatternSearch(dim, lower, upper, horizon=horizon, seed=seed, **options)
    if name == "baseline":
        from .baseline import OptunaSearch

        return OptunaSearch(dim, lower, upper, horizon=horizon, seed=seed, **options)
    if name == "hybrid":
        return HybridSearch(dim, lower, upper, horizon=horizon, seed=seed, **options)
    if name == "sens":
        return SensitivitySearch(dim, lower, upper, horizon=horizon, seed=seed, **options)
    if name == "ac":
        return AdaptiveCoordinateSearch(dim, lower, upper, horizon=horizon, seed=seed, **options)
    if name == "ilc":
        return ILCSearch(dim, lower, upper, horizon=horizon, seed=seed, **options)
    if name == "adaptive":
        return ModelAdaptiveSearch(dim, lower, upper, horizon=horizon, seed=seed, **options)
    raise SearchError(f"search = {name!r} is not known; use one of {', '.join(SEARCHES)}")


def _check_options(name: str, options: dict) -> None:
    """Refuse options a search does not take (one line, naming them and the known ones)."""
    import inspect

    classes = {
        "bo": [BayesianSearch],
        "nm": [NelderMeadSearch],
        "ps": [PatternSearch],
        "hybrid": [HybridSearch, BayesianSearch],
        "sens": [SensitivitySearch],
        "ac": [AdaptiveCoordinateSearch],
    }.get(name)
    if classes is None:
        return
    known = set()
    for cls in classes:
        known |= {
            p.name
            for p in inspect.signature(cls.__init__).parameters.values()
            if p.kind is p.KEYWORD_ONLY and p.name not in ("horizon", "seed")
        }
    bad = sorted(set(options) - known)
    if bad:
        raise SearchError(
            f"search {name!r}: option {', '.join(bad)} is not known; its options are {', '.join(sorted(known))}"
        )


__all__ = [
    "ILCInput",
    "ILCSearch",
    "ilc_contraction",
    "ilc_update_matrix",
    "ModelAdaptiveSearch",
    "FluxLinkageModel",
    "SEARCHES",
    "SENSITIVITY_SEARCHES",
    "AdaptiveCoordinateSearch",
    "SensitivitySearch",
    "fisher_basis",
    "Search",
    "SearchError",
    "BayesianSearch",
    "HybridSearch",
    "NelderMeadSearch",
    "PatternSearch",
    "make_search",
    "merge_observations",
    "pattern_offsets",
    "regular_simplex",
]
