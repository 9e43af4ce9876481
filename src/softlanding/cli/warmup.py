"""``softlanding warmup``: compile every compiled (numba) entry point once, with a progress bar.

The compiled kernels are cached on disk (``NUMBA_CACHE_DIR``, by default
``~/.cache/softlanding/numba-<hash of the sources>``); on a fresh machine, or after an update of
the package, the first command that needs a kernel compiles it, which takes tens of seconds per
group (measured: 34 s for the first ``softlanding simulate``, 1.7 s with a warm cache). ``warmup``
does all of it ahead; :func:`cold_cache_notice` tells a user at a terminal why the first command is
slow.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import typer

from .common import friendly
from .progress import progress_bar, quiet_option


def numba_cache() -> Path | None:
    """The on-disk cache of the compiled kernels (None: numba's default next to the sources)."""
    cache = os.environ.get("NUMBA_CACHE_DIR")
    return Path(cache) if cache else None


def cache_is_cold() -> bool:
    """True when the simulator's integrator has not been compiled into the cache yet."""
    cache = numba_cache()
    if cache is None:
        return False  # numba's own locations: nothing to tell
    return not any(cache.glob("*/kernel.*.nbi"))


def cold_cache_notice(command: str | None) -> None:
    """One line on stderr (a terminal only) when ``command`` is about to compile the kernels."""
    if command in (None, "actuators", "warmup") or not cache_is_cold():
        return
    try:
        terminal = sys.stderr.isatty()
    except (AttributeError, ValueError):
        terminal = False
    if terminal:
        typer.echo(
            f"first use: compiling the numerical kernels (numba) once, about 30-60 s per group of "
            f"them; they are cached in {numba_cache()} for later runs ('softlanding warmup' compiles "
            "all of them ahead)",
            err=True,
        )


def _steps():
    """(what, function) for every group of compiled entry points, each a small run of the public API."""
    import numpy as np

    import softlanding as sl

    def simulator_fk():
        valve = sl.preset("thesis-table-3.1")
        sl.simulate(valve, 50.0, operation="making")
        sl.simulate(
            valve, sl.piecewise_constant([0.0, 4e-3], [50.0, -50.0]), operation="making", t_end=8e-3, diode=True
        )

    def simulator_current():
        sl.simulate(sl.preset("thesis-table-3.1"), 1.0, input="current", operation="making", t_end=5e-3)

    def simulator_ja():
        sl.simulate(sl.preset("thesis-table-6.1"), 0.0, model="ja", operation="breaking", t_end=5e-3)

    def simulator_gp():
        from ..identification import NO_NOISE, generate_core_record

        generate_core_record(
            sl.preset("thesis-table-2.2"),
            "gp",
            preisach="synthetic-valve",
            amplitudes=(2.0,),
            periods=1,
            sampling_rate=5e3,
            noise=NO_NOISE,
        )

    def batch():
        from ..thesis import chapter3

        chapter3.open_loop_study("uncontrolled", "voltage", 0.0, n_runs=4, chunk_size=4)

    def sliding_mode():
        from ..thesis import chapter5

        chapter5.sampling_rate_sweep(sample_periods=(2e-5,), baseline=False)

    def estimators():
        from ..estimation import ProcessNoise, estimate, estimator_model_for_record
        from ..thesis import chapter6

        record = chapter6.reference_cycle().record(rng=0)
        model, _ = estimator_model_for_record(sl.preset("thesis-table-6.1"), record)
        for name in ("ekf", "ertss"):
            estimate(record, model, estimator=name, Q=ProcessNoise(7.4e-9, 5.2e-5, 2.7e-9))

    def bayesian_search():
        from ..control import make_search

        search = make_search("bo", 2, np.zeros(2), np.ones(2), horizon=8, seed=0)
        for _ in range(6):
            chi = search.ask()
            search.tell(chi, float(np.sum((np.asarray(chi) - 0.3) ** 2)))

    return [
        ("simulator, RAM-FK (voltage, diode)", simulator_fk),
        ("simulator, current input", simulator_current),
        ("simulator, RAM-JA", simulator_ja),
        ("simulator, RAM-GP", simulator_gp),
        ("batch runs (Monte Carlo)", batch),
        ("sliding-mode sampled-data loop", sliding_mode),
        ("estimators (EKF, ERTSS)", estimators),
        ("run-to-run Bayesian optimization", bayesian_search),
    ]


@friendly
def warmup(quiet: bool = quiet_option()):
    """Compile every numerical kernel once (minutes on a fresh machine), so later commands start at once."""
    steps = _steps()
    was_cold = cache_is_cold()
    t0 = time.perf_counter()
    times = []
    with progress_bar("compiling", unit="groups", quiet=quiet) as bar:
        if bar is not None:
            bar(0, len(steps))
        for k, (what, run) in enumerate(steps):
            t = time.perf_counter()
            run()
            times.append((what, time.perf_counter() - t))
            if bar is not None:
                bar(k + 1, len(steps))
    for what, dt in times:
        typer.echo(f"  {what:36s} {dt:6.1f} s")
    state = "compiled" if was_cold else "loaded (the cache was warm)"
    typer.echo(f"{len(steps)} groups of kernels {state} in {time.perf_counter() - t0:.1f} s; cache: {numba_cache()}")
