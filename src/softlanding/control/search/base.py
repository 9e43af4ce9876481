"""Common ask/tell interface of the run-to-run search functions (SEARCH of Algorithm 4.1).

Every search proposes one decision vector per call and learns from one observed cost per call:

>>> s = make_search("nm", dim=2, lower=[-1, -1], upper=[1, 1], seed=0)   # doctest: +SKIP
>>> chi = s.ask()                  # χ^1
>>> s.tell(chi, psi)               # ψ^1 observed on the plant
>>> chi = s.ask()                  # χ^2 = SEARCH(χ^1, ψ^1)

``ask`` is idempotent until the next ``tell`` (a resumed session asks again and gets the same
point). ``get_state``/``set_state`` round-trip the complete internal state through JSON-able
dicts, so a session stored in SQLite continues with bit-identical decisions.
"""

from __future__ import annotations

import base64
import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from ...errors import ParameterError

__all__ = ["Search", "SearchError", "rng_from_state", "encode_array", "decode_array"]


class SearchError(ParameterError):
    """Misuse of a search object (telling a point that was not asked, bad state, bad options)."""


def encode_array(a) -> dict:
    a = np.ascontiguousarray(np.asarray(a, dtype=float))
    return {"shape": list(a.shape), "data": base64.b64encode(a.tobytes()).decode("ascii")}


def decode_array(d) -> np.ndarray:
    return np.frombuffer(base64.b64decode(d["data"]), dtype=float).reshape(d["shape"]).copy()


def rng_from_state(state) -> np.random.Generator:
    g = np.random.Generator(np.random.PCG64())
    g.bit_generator.state = state
    return g


class Search(ABC):
    """Base class: box-bounded minimization of a noisy black-box cost, one evaluation per call.

    Parameters
    ----------
    dim : int
        Dimension d of the decision vector.
    lower, upper : array_like (d,)
        Absolute bounds χ_lb,abs, χ_ub,abs of the decision vector.
    horizon : int
        Planned number of commutations (Δj of (4.37) counts down from it).
    seed : int
        Seed of the search's own random stream (random rotations, candidate points).
    """

    name = "base"

    def __init__(self, dim: int, lower, upper, *, horizon: int = 200, seed: int = 0):
        if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
            raise SearchError(f"dim = {dim!r}: give a positive integer dimension")
        self.dim = int(dim)
        lo = np.broadcast_to(np.asarray(lower, float), (self.dim,)).copy()
        hi = np.broadcast_to(np.asarray(upper, float), (self.dim,)).copy()
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise SearchError(f"bounds lower = {lo.tolist()}, upper = {hi.tolist()}: need finite lower < upper")
        self.lower, self.upper = lo, hi
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise SearchError(f"horizon = {horizon!r}: give the planned number of commutations (>= 1)")
        self.horizon = int(horizon)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise SearchError(f"seed = {seed!r}: give a non-negative integer")
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.n_told = 0
        self._pending: np.ndarray | None = None

    # -------------------------------------------------------------------------- interface
    def ask(self) -> np.ndarray:
        """The next decision vector χ^{j+1} (the same one until :meth:`tell`)."""
        if self._pending is None:
            x = np.asarray(self._propose(), float)
            self._pending = np.clip(x, self.lower, self.upper)
        return self._pending.copy()

    def tell(self, chi, psi: float) -> None:
        """Learn the observed cost ``psi`` of the decision ``chi`` (the one :meth:`ask` gave)."""
        chi = np.asarray(chi, float).ravel()
        if chi.shape != (self.dim,):
            raise SearchError(f"tell: decision vector has {chi.size} entries, the search has dim = {self.dim}")
        psi = float(psi)
        if not math.isfinite(psi):
            raise SearchError(f"tell: cost {psi!r} is not finite")
        if self._pending is None:
            self.ask()
        if not np.array_equal(chi, self._pending):
            raise SearchError(
                "tell: the decision vector is not the one ask() proposed; "
                "R2R searches learn only the points they asked for"
            )
        self._pending = None
        self.n_told += 1
        self._learn(chi, psi)

    def step(self, chi, psi: float) -> np.ndarray:
        """SEARCH(χ^j, ψ^j) → χ^{j+1} of Algorithms 4.2, A.1, A.2 (tell, then ask)."""
        self.tell(chi, psi)
        return self.ask()

    @property
    def remaining(self) -> int:
        """Δj: commutations left after the one just evaluated (≥ 1), (4.37)."""
        return max(self.horizon - self.n_told, 1)

    # -------------------------------------------------------------------------- state
    def get_state(self) -> dict[str, Any]:
        """JSON-able snapshot of the complete state (configuration included)."""
        st = {
            "search": self.name,
            "config": self.config(),
            "n_told": self.n_told,
            "rng": self.rng.bit_generator.state,
            "pending": None if self._pending is None else encode_array(self._pending),
        }
        st["internal"] = self._get_internal()
        return st

    def set_state(self, state: dict) -> None:
        if not isinstance(state, dict) or state.get("search") != self.name:
            raise SearchError(f"state is not a {self.name} search state")
        if state.get("config") != self.config():
            raise SearchError("state was saved by a search with another configuration")
        self.n_told = int(state["n_told"])
        self.rng = rng_from_state(state["rng"])
        self._pending = None if state["pending"] is None else decode_array(state["pending"])
        self._set_internal(state["internal"])

    def config(self) -> dict:
        return {
            "dim": self.dim,
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "horizon": self.horizon,
            "seed": self.seed,
            **self._options(),
        }

    # -------------------------------------------------------------------------- subclass hooks
    @abstractmethod
    def _propose(self) -> np.ndarray: ...

    @abstractmethod
    def _learn(self, chi: np.ndarray, psi: float) -> None: ...

    @abstractmethod
    def _get_internal(self) -> dict: ...

    @abstractmethod
    def _set_internal(self, d: dict) -> None: ...

    def _options(self) -> dict:
        return {}

    @abstractmethod
    def best(self) -> tuple[np.ndarray, float]:
        """Current best decision and its (estimated) cost."""
