"""R2R-BO step time (k_max = 50, d = 6, acquisition maximized) against optuna's TPE baseline.

Run: ``.venv/bin/python benchmarks/bench_r2r.py``. Prints the median and 90th percentile of one
tell + ask, measured on a noisy quadratic after the data set has filled up to k_max.
"""

import time

import numpy as np

from softlanding.control.search import make_search


def cost(x, rng):
    return float(np.sum((x - 0.2) ** 2) + 0.02 * rng.standard_normal() ** 2)


def bench(name, d=6, n=250, warm=60, **kw):
    rng = np.random.default_rng(0)
    s = make_search(name, d, -np.ones(d), np.ones(d), horizon=n, seed=0, **kw)
    times = []
    for j in range(n):
        x = s.ask()
        c = cost(x, rng)
        t0 = time.perf_counter()
        s.tell(x, c)
        s.ask()
        if j >= warm:
            times.append(time.perf_counter() - t0)
    stored = getattr(s, "n_stored", None)
    t = np.array(times) * 1e3
    print(f"{name:9s} step median {np.median(t):7.3f} ms  p90 {np.percentile(t, 90):7.3f} ms"
          + (f"  stored points {stored}" if stored is not None else ""))


if __name__ == "__main__":
    bench("bo", k_max=50)
    bench("baseline")
    bench("nm")
    bench("ps")
