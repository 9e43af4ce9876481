"""Start-up time of the command-line tools.

numba's CPU target, on its first use in a process (even to load a function from the on-disk
cache), imports ``numba.np.arraymath``, which imports ``scipy.linalg`` only to record whether a
BLAS is available (about 0.5 s here). The simulator needs no BLAS, so commands that only simulate
call :func:`fast_numba_startup` first: it lets numba run that check with scipy hidden, then
restores the flag to its true value, so later compilations that do use BLAS behave as usual
(``np.dot``, ``np.linalg`` check for scipy again when they are compiled).
"""

from __future__ import annotations

import importlib.util
import sys


class _HideScipy:
    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ImportError("hidden during numba start-up")
        return None


def fast_numba_startup() -> None:
    """Initialize numba's array-math registry without importing scipy (see module docstring)."""
    if "numba.np.arraymath" in sys.modules or "scipy" in sys.modules:
        return
    hider = _HideScipy()
    sys.meta_path.insert(0, hider)
    try:
        import numba.np.arraymath as arraymath
    finally:
        sys.meta_path.remove(hider)
    arraymath._HAVE_BLAS = importlib.util.find_spec("scipy") is not None
