"""Off-the-shelf baseline: optuna's TPE sampler behind the same ask/tell interface.

This is what a user would otherwise pick for a noisy black-box minimization (optional extra
``softlanding[r2r]``). Its state (the optuna study with its sampler's random state) is kept as
a pickled blob inside the JSON state, so a resumed session continues identically.
"""

from __future__ import annotations

import base64
import pickle

import numpy as np

from .base import Search, SearchError

__all__ = ["OptunaSearch"]


def _optuna():
    try:
        import optuna
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise SearchError("the baseline search needs optuna: pip install 'softlanding[r2r]'") from exc
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


class OptunaSearch(Search):
    """optuna TPE sampler (seeded), box bounds as uniform float distributions.

    Parameters
    ----------
    n_startup_trials : int
        Random trials before TPE takes over (optuna's default 10).
    """

    name = "baseline"

    def __init__(self, dim, lower, upper, *, horizon=200, seed=0, n_startup_trials=10):
        super().__init__(dim, lower, upper, horizon=horizon, seed=seed)
        self.n_startup_trials = int(n_startup_trials)
        self._new_study()

    def _new_study(self):
        optuna = _optuna()
        sampler = optuna.samplers.TPESampler(seed=self.seed, n_startup_trials=self.n_startup_trials)
        self.study = optuna.create_study(direction="minimize", sampler=sampler)
        self.dists = {
            f"x{q}": optuna.distributions.FloatDistribution(float(self.lower[q]), float(self.upper[q]))
            for q in range(self.dim)
        }
        self.trial = None

    def _options(self):
        return {"n_startup_trials": self.n_startup_trials}

    def _propose(self):
        self.trial = self.study.ask(self.dists)
        return np.array([self.trial.params[f"x{q}"] for q in range(self.dim)])

    def _learn(self, chi, psi):
        if self.trial is None:
            raise SearchError("baseline: no trial is pending")
        self.study.tell(self.trial, psi)
        self.trial = None

    def best(self):
        t = self.study.best_trial
        return np.array([t.params[f"x{q}"] for q in range(self.dim)]), float(t.value)

    def _get_internal(self):
        blob = pickle.dumps((self.study, None if self.trial is None else self.trial.number))
        return {"study": base64.b64encode(blob).decode("ascii")}

    def _set_internal(self, d):
        study, number = pickle.loads(base64.b64decode(d["study"]))
        self.study = study
        self.dists = {
            f"x{q}": _optuna().distributions.FloatDistribution(float(self.lower[q]), float(self.upper[q]))
            for q in range(self.dim)
        }
        self.trial = None
        if number is not None:
            from optuna.trial import Trial

            self.trial = Trial(
                self.study, self.study._storage.get_trial_id_from_study_id_trial_number(self.study._study_id, number)
            )
