"""Monte Carlo engine of the thesis' studies: perturbed draws, seeded chunks, local or dask execution.

Every later study (Section 3.5.2, Chapters 4 and 6) is a set of independent *runs* numbered
0 … n_runs − 1. The engine

* gives run ``k`` its own random stream, ``numpy.random.SeedSequence(seed, spawn_key=(k,))``
  (the ``k``-th child of ``SeedSequence(seed).spawn``), so a run's draws depend only on
  ``(seed, k)`` — never on the chunking, the number of workers or the order of execution;
* splits the runs into fixed chunks ``[j·chunk_size, (j+1)·chunk_size)`` and calls a *task*
  ``task(chunk_indices, rng_seeds, **params) -> dict of arrays`` (a top-level, picklable function)
  once per chunk, where ``rng_seeds[i]`` are the 4 uint32 state words of run ``chunk_indices[i]``
  (``numpy.random.default_rng(rng_seeds[i])`` opens its stream);
* executes the chunks in this process (numba ``prange`` threads inside each chunk, the default),
  in a local process pool, or on dask.distributed (``workers=N`` starts a ``LocalCluster`` of N
  single-threaded worker processes; ``scheduler=ADDRESS`` connects to a running scheduler);
* writes every finished chunk into a SQLite file (``store=PATH``) in its own transaction, so an
  interrupted study keeps what is finished and a rerun with the same arguments computes only the
  missing chunks; :func:`load_study` reads a store back;
* reports its progress to a callback (the command line draws a progress bar on stderr).

Storage format. SQLite comes with Python (no dependency such as pyarrow for Parquet), keeps a
whole study in one file, and commits each chunk atomically: a process killed in the middle of a
write leaves the previous chunks intact (rollback journal). Chunks are stored as ``.npy``-encoded
arrays (one BLOB per array and chunk), so any numeric dtype and shape round-trips bit for bit;
the study's identity (task, seed, chunk size, a hash of the parameters) is kept in a ``meta``
table, and a rerun against a store of another study is refused instead of mixing results. Every
store carries ``PRAGMA application_id`` :data:`STORE_APPLICATION_ID`; any other file (an unrelated
SQLite database, an R2R session file) is refused untouched, and reading (:func:`load_study`) opens
the file read-only.

Perturbed parameters. :func:`draw_parameters` implements (3.64)-(3.67): z_min and z_max are
normal with standard deviation (z_max − z_min)·σ_p (3.65), the other parameters of (3.64) with
p_nom·σ_p (3.66), and the coil resistance with R_nom·α_R·σ_T (3.67; the printed standard
deviation α_R σ_T is dimensionless, so it is read as relative to R_nom — see :data:`ALPHA_R_COPPER`
and docs/thesis-corrections.md#c-3-67-resistance).
:func:`commutation_task` applies a fixed input signal to perturbed actuators with the compiled
batch kernel and returns contact velocities, the equivalent contact velocity (3.68) and bounces;
:func:`summarize_commutations` gives the mean, quartiles and bounce fraction per operation.
:func:`compress_signal` thins the knots of a densely sampled piecewise-linear input within a
stated tolerance (the kernel ends a step at every knot, so knots, not dynamics, set the cost of
a 1 µs-sampled full-cycle signal).

Executors, measured (``benchmarks/bench_montecarlo.py``): inline execution with the kernel's
numba threads is the default; a pool of spawned processes pays ~1.5-5 s of start-up (imports,
kernel cache) per worker and gains nothing on 2 cores; dask is for more machines.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import sqlite3
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import ParameterError, SimulationError
from ..model.parameters import ActuatorParameters, at_added_default

# the perturbed parameter vector p of (3.64), in the order in which the normal deviates are drawn
# (the resistance, (3.67), is drawn after them)
from .perturbation import PERTURBED_PARAMETERS

#: Temperature coefficient of the copper coil resistance α_R [1/K], Section 3.5.2 below (3.67).
ALPHA_R_COPPER = 0.004


#: Relative standard deviation σ_p of the unit-to-unit variation, Section 3.5.2.
SIGMA_P_THESIS = 0.01

SCHEMA_VERSION = 1
#: ``PRAGMA application_id`` of softlanding Monte Carlo stores ("SLMC" in ASCII). Stores written
#: before it was set (application id 0 with exactly this module's tables and a fingerprint) are
#: still read, and stamped when a study resumes into them.
STORE_APPLICATION_ID = 0x534C4D43
_STORE_TABLES = {"meta", "chunks", "arrays"}


# ----------------------------------------------------------------------------------------- seeds
def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        raise ParameterError(f"seed = {seed!r}: give a non-negative integer")
    return int(seed)


def run_seeds(seed: int, indices) -> np.ndarray:
    """State words (len(indices) × 4, uint32) of the runs ``indices`` of a study seeded ``seed``.

    Row ``i`` is ``SeedSequence(seed, spawn_key=(indices[i],)).generate_state(4)``, i.e. the
    ``indices[i]``-th child of ``SeedSequence(seed).spawn(...)``; ``default_rng(row)`` opens the
    run's stream. It depends only on (seed, run index).
    """
    seed = _check_seed(seed)
    idx = np.asarray(indices, dtype=np.int64).ravel()
    if idx.size and idx.min() < 0:
        raise ParameterError("run indices must be non-negative")
    out = np.empty((idx.size, 4), dtype=np.uint32)
    for i, k in enumerate(idx):
        out[i] = np.random.SeedSequence(seed, spawn_key=(int(k),)).generate_state(4)
    return out


def chunk_ranges(n_runs: int, chunk_size: int) -> list[tuple[int, int]]:
    """The fixed chunks [start, stop) of a study (independent of how they are executed)."""
    return [(s, min(s + chunk_size, n_runs)) for s in range(0, n_runs, chunk_size)]


# ------------------------------------------------------------------------------- perturbed draws
def draw_parameters(
    actuator,
    rng_seeds: np.ndarray,
    *,
    sigma_p: float = SIGMA_P_THESIS,
    sigma_temperature: float = 0.0,
    alpha_R: float = ALPHA_R_COPPER,
    model: str = "fk",
) -> np.ndarray:
    """Packed kernel parameters of perturbed actuators, one row per run, (3.64)-(3.67).

    Parameters
    ----------
    actuator : ActuatorParameters
        Nominal parameter set p_nom.
    rng_seeds : ndarray (n × 4, uint32)
        Per-run state words from :func:`run_seeds`.
    sigma_p : float
        Relative standard deviation σ_p of the unit-to-unit variation (thesis: 0.01). z_min and
        z_max get the absolute standard deviation (z_max,nom − z_min,nom)·σ_p (3.65), the other
        parameters of (3.64) p_nom·σ_p (3.66).
    sigma_temperature : float
        Standard deviation σ_T of the coil temperature [K]; R ~ N(R_nom, (R_nom α_R σ_T)²) (3.67).
    alpha_R : float
        Temperature coefficient of the coil resistance [1/K] (copper: 0.004).
    model : {"fk", "ja"}
        Which core parameters are packed (RAM-FK R_c0, φ_sat are perturbed; RAM-JA core
        parameters are left nominal).

    Returns
    -------
    ndarray (n × N_PARAMS)
        Row ``i`` uses only the stream of run ``i``: 10 normal deviates in the order of
        :data:`PERTURBED_PARAMETERS`, then one for R.

    Raises
    ------
    ParameterError
        For σ_p outside [0, 0.2), σ_T < 0 or α_R σ_T ≥ 0.2, or a draw that is not physical
        (a non-positive parameter, z_min ≥ z_max) — never a silently clipped value.
    """
    from .perturbation import unit_to_unit
    from .simulate import pack_parameters

    sigma_p = float(sigma_p)
    sigma_temperature = float(sigma_temperature)
    alpha_R = float(alpha_R)
    if not (math.isfinite(sigma_p) and 0.0 <= sigma_p < 0.2):
        raise ParameterError(f"sigma_p = {sigma_p!r}: give a relative standard deviation in [0, 0.2)")
    if not (math.isfinite(sigma_temperature) and sigma_temperature >= 0.0):
        raise ParameterError(f"sigma_temperature = {sigma_temperature!r} K: give a non-negative standard deviation")
    if not (math.isfinite(alpha_R) and alpha_R >= 0.0):
        raise ParameterError(f"alpha_R = {alpha_R!r} 1/K: give a non-negative temperature coefficient")
    if alpha_R * sigma_temperature >= 0.2:
        raise ParameterError(
            f"alpha_R·sigma_temperature = {alpha_R * sigma_temperature:g}: the relative spread of R must stay "
            "below 0.2 (a normal draw could make R negative); lower sigma_temperature"
        )
    seeds = np.asarray(rng_seeds)
    if seeds.ndim != 2 or seeds.shape[1] != 4:
        raise ParameterError("rng_seeds must be an (n, 4) array of state words from run_seeds")
    perturbation = unit_to_unit(
        pack_parameters(actuator, model),
        actuator.z_max - actuator.z_min,
        sigma_p=sigma_p,
        sigma_temperature=sigma_temperature,
        alpha_R=alpha_R,
        core_perturbed=model == "fk",
    )
    n = seeds.shape[0]
    eps = np.empty((n, len(PERTURBED_PARAMETERS) + 1))
    for i in range(n):
        eps[i] = np.random.default_rng(seeds[i]).standard_normal(len(PERTURBED_PARAMETERS) + 1)
    return perturbation.rows(
        eps,
        draw="draw {} of this chunk",
        fix=f"with sigma_p = {sigma_p:g}, sigma_temperature = {sigma_temperature:g} K, use smaller standard deviations",
    )


# ---------------------------------------------------------------------------------- fingerprint
def _feed(h, obj) -> None:
    """Feed a canonical byte form of ``obj`` into the hash ``h`` (arrays by dtype, shape and bytes)."""
    if obj is None or isinstance(obj, (bool, str)):
        h.update(f"{type(obj).__name__}:{obj!s};".encode())
    elif isinstance(obj, (int, np.integer)):
        h.update(f"int:{int(obj)};".encode())
    elif isinstance(obj, (float, np.floating)):
        h.update(f"float:{float(obj).hex()};".encode())
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(f"nd:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes() if a.dtype != object else repr(a.tolist()).encode())
    elif isinstance(obj, Mapping):
        h.update(b"{")
        for k in sorted(obj, key=str):
            _feed(h, str(k))
            _feed(h, obj[k])
        h.update(b"}")
    elif isinstance(obj, (list, tuple)):
        h.update(b"[")
        for v in obj:
            _feed(h, v)
        h.update(b"]")
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"dc:{_legacy_module(type(obj).__module__)}.{type(obj).__qualname__};".encode())
        for f in dataclasses.fields(obj):
            if f.compare and not _added_at_default(obj, f.name):
                _feed(h, f.name)
                value = getattr(obj, f.name)
                _feed(h, _legacy_description(value) if f.name == "description" else value)
    else:
        h.update(f"repr:{type(obj).__qualname__}:{obj!r};".encode())


def _added_at_default(obj, name: str) -> bool:
    """A field added after stores were written, at the value that gives the earlier behaviour
    (:data:`softlanding.model.parameters.ADDED_FIELDS`): left out of the fingerprint."""
    return isinstance(obj, ActuatorParameters) and at_added_default(name, getattr(obj, name))


def study_fingerprint(task: Callable, seed: int, chunk_size: int, params: Mapping[str, Any]) -> str:
    """SHA-256 of what determines a study's results (task name, seed, chunk size, parameters)."""
    h = hashlib.sha256()
    _feed(h, ["softlanding-study", SCHEMA_VERSION, _task_name(task), int(seed), int(chunk_size), dict(params)])
    return h.hexdigest()


#: Modules that moved in version 0.2 (the library/thesis layout), mapped to the names they had when
#: the stores written by version 0.1 were fingerprinted. Task and parameter-class names enter the
#: fingerprint through these names, so a store keeps its identity across the move: an interrupted
#: study of 0.1 resumes instead of being refused as another study.
LEGACY_MODULES = {
    "softlanding.model.parameters": "softlanding.actuators.parameters",
    "softlanding.model.reduced": "softlanding.actuators.reduced",
    "softlanding.model.angular": "softlanding.actuators.angular",
    "softlanding.model.preisach": "softlanding.physics.preisach",
    "softlanding.records": "softlanding.identification.records",
    "softlanding.sim.montecarlo": "softlanding.studies.montecarlo",
    # PreisachMemory (a possible study parameter) moved from sim/gp.py, merged into the one integrator
    "softlanding.sim.layout": "softlanding.sim.gp",
    "softlanding.thesis.chapter2": "softlanding.studies.chapter2",
    "softlanding.thesis.chapter3": "softlanding.studies.chapter3",
    "softlanding.thesis.chapter4": "softlanding.studies.chapter4",
    "softlanding.thesis.chapter5": "softlanding.studies.chapter5",
    "softlanding.thesis.chapter6": "softlanding.studies.chapter6",
}


def _legacy_module(module: str) -> str:
    return LEGACY_MODULES.get(module, module)


#: Version 0.1 of the bundled presets' descriptions pointed to the list of thesis corrections by
#: another name than docs/thesis-corrections.md (no other difference). A parameter set's description
#: enters the fingerprint, so it is fed with the 0.1 wording: stores written by 0.1 keep their
#: identity. The pair is historical text for that purpose only (tests/test_docs_references.py allows
#: exactly this line).
LEGACY_DESCRIPTION_TERM = ("docs/thesis-corrections.md", "ERRATA")  # 0.1 wording, for fingerprints only


def _legacy_description(text):
    current, legacy = LEGACY_DESCRIPTION_TERM
    return text.replace(current, legacy) if isinstance(text, str) else text


def _task_name(task) -> str:
    module = _legacy_module(getattr(task, "__module__", "?"))
    return f"{module}.{getattr(task, '__qualname__', repr(task))}"


# ---------------------------------------------------------------------------------------- store
def _encode(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(a), allow_pickle=False)
    return buf.getvalue()


def _decode(b: bytes) -> np.ndarray:
    return np.load(io.BytesIO(b), allow_pickle=False)


class StudyStore:
    """SQLite file holding the finished chunks of one study (see the module docstring).

    ``readonly=True`` opens an existing store without writing anything to it (:func:`load_study`).
    A file that is not a store of this toolkit is refused before anything is written to it.
    """

    def __init__(self, path: str | os.PathLike, readonly: bool = False):
        self.path = Path(path)
        if self.path.exists() and self.path.is_dir():
            raise ParameterError(f"store = {str(self.path)!r} is a directory; give a file name such as study.sqlite")
        if not self.path.parent.exists():
            raise ParameterError(f"store = {str(self.path)!r}: the folder {str(self.path.parent)!r} does not exist")
        exists = self.path.exists() and self.path.stat().st_size > 0
        if readonly and not exists:
            raise ParameterError(f"store = {str(self.path)!r}: no such study file; run the study with --store first")
        try:
            legacy = self._identify() if exists else False
            if readonly:
                self.db = sqlite3.connect(f"file:{self.path.resolve().as_posix()}?mode=ro", uri=True, timeout=60.0)
                return
            self.db = sqlite3.connect(str(self.path), timeout=60.0)
            if exists and not legacy:
                return
            with self.db:
                self.db.execute(f"PRAGMA application_id={STORE_APPLICATION_ID}")
                self.db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
                self.db.execute(
                    "CREATE TABLE IF NOT EXISTS chunks (start INTEGER PRIMARY KEY, stop INTEGER NOT NULL, "
                    "wall_time REAL NOT NULL, created REAL NOT NULL)"
                )
                self.db.execute(
                    "CREATE TABLE IF NOT EXISTS arrays (start INTEGER NOT NULL, name TEXT NOT NULL, "
                    "data BLOB NOT NULL, PRIMARY KEY (start, name))"
                )
        except sqlite3.DatabaseError as exc:
            raise ParameterError(
                f"store = {str(self.path)!r} is not a study file ({exc}); give another --store"
            ) from None

    def _identify(self) -> bool:
        """Refuse an existing file that is not a store (read-only look); True for a store without id."""
        where = f"store = {str(self.path)!r}"
        with open(self.path, "rb") as fh:
            if fh.read(16) != b"SQLite format 3\x00":
                raise ParameterError(f"{where} is not a study file (not an SQLite file); give another --store")
        ro = sqlite3.connect(f"file:{self.path.resolve().as_posix()}?mode=ro", uri=True)
        try:
            app = ro.execute("PRAGMA application_id").fetchone()[0]
            if app == STORE_APPLICATION_ID:
                return False
            tag = app.to_bytes(4, "big", signed=app < 0).decode("latin-1") if app else ""
            if tag.startswith("SL") and tag.isprintable():  # the toolkit's other files, e.g. "SLR2" R2R sessions
                raise ParameterError(
                    f"{where} is another softlanding file (application id {tag!r}, e.g. an R2R "
                    "session), not a Monte Carlo store; it was not changed; give another --store"
                )
            tables = {r[0] for r in ro.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if (
                app == 0
                and tables == _STORE_TABLES
                and ro.execute("SELECT 1 FROM meta WHERE key='fingerprint'").fetchone() is not None
            ):
                return True
            raise ParameterError(
                f"{where} is an SQLite file of another application (tables: "
                f"{', '.join(sorted(tables)) or 'none'}); it was not changed; give another --store"
            )
        finally:
            ro.close()

    # metadata ------------------------------------------------------------------------------
    def meta(self) -> dict:
        return {k: json.loads(v) for k, v in self.db.execute("SELECT key, value FROM meta")}

    def set_meta(self, **kv) -> None:
        with self.db:
            for k, v in kv.items():
                self.db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (k, json.dumps(v)))

    # chunks --------------------------------------------------------------------------------
    def finished(self) -> dict[int, int]:
        """{start: stop} of the stored chunks."""
        return dict(self.db.execute("SELECT start, stop FROM chunks"))

    def write_chunk(self, start: int, stop: int, arrays: Mapping[str, np.ndarray], wall_time: float) -> None:
        """Store one chunk in a single transaction (all of it or nothing)."""
        with self.db:
            self.db.execute("DELETE FROM arrays WHERE start = ?", (start,))
            self.db.execute(
                "INSERT OR REPLACE INTO chunks (start, stop, wall_time, created) VALUES (?, ?, ?, ?)",
                (start, stop, float(wall_time), time.time()),
            )
            self.db.executemany(
                "INSERT INTO arrays (start, name, data) VALUES (?, ?, ?)",
                [(start, k, sqlite3.Binary(_encode(np.asarray(v)))) for k, v in arrays.items()],
            )

    def read_chunk(self, start: int) -> dict[str, np.ndarray]:
        out = {}
        for k, b in self.db.execute("SELECT name, data FROM arrays WHERE start = ?", (start,)):
            try:
                out[k] = _decode(b)
            except (ValueError, TypeError, EOFError, OSError) as exc:
                raise ParameterError(
                    f"store = {str(self.path)!r}: array {k!r} of the chunk from run {start} is "
                    f"damaged ({str(exc)[:80]}); rerun the study into a new --store"
                ) from None
        return out

    def chunk_wall_time(self) -> float:
        r = self.db.execute("SELECT SUM(wall_time) FROM chunks").fetchone()[0]
        return float(r or 0.0)

    def close(self) -> None:
        self.db.close()


# --------------------------------------------------------------------------------------- result
@dataclass
class StudyResult:
    """Arrays of a finished (or partial) study, concatenated in run order.

    Attributes
    ----------
    arrays : dict of ndarray
        Each array has one row per run (first axis), rows 0 … n_runs − 1 (partial loads: the
        runs listed in ``run_index``).
    n_runs, seed, chunk_size : int
    params : dict
        JSON description of the study's parameters (as recorded in the store).
    run_index : ndarray of int
        Run number of each row.
    wall_time : float
        Wall time of this call [s].
    compute_time : float
        Sum of the wall times of all chunks when they were computed [s].
    chunks_computed, chunks_loaded : int
        Chunks computed by this call and chunks found in the store.
    executor : str
        Where the chunks of this call ran ("inline", "processes", "dask", "store").
    complete : bool
    """

    arrays: dict
    n_runs: int
    seed: int
    chunk_size: int
    params: dict = field(default_factory=dict)
    run_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    wall_time: float = 0.0
    compute_time: float = 0.0
    chunks_computed: int = 0
    chunks_loaded: int = 0
    executor: str = "inline"
    complete: bool = True
    store: str | None = None

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    def __contains__(self, key: str) -> bool:
        return key in self.arrays

    def keys(self):
        return self.arrays.keys()

    computed_runs: int = 0

    @property
    def runs_per_second(self) -> float:
        """Runs computed per second of wall time by this call (NaN when nothing was computed)."""
        if self.computed_runs == 0 or self.wall_time <= 0:
            return float("nan")
        return self.computed_runs / self.wall_time


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    if not parts:
        return {}
    keys = list(parts[0])
    return {k: np.concatenate([p[k] for p in parts], axis=0) for k in keys}


def load_study(path: str | os.PathLike, *, allow_partial: bool = False) -> StudyResult:
    """Read a study back from its SQLite store.

    Parameters
    ----------
    path : file written by :func:`run_study` (``store=``).
    allow_partial : bool
        Return the finished chunks of an interrupted study instead of raising.

    Raises
    ------
    ParameterError
        If the file does not exist, is not a study, or is incomplete (unless ``allow_partial``).
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"store = {str(path)!r}: no such study file; run the study with --store first")
    st = StudyStore(path, readonly=True)
    try:
        meta = st.meta()
        if "fingerprint" not in meta:
            raise ParameterError(f"store = {str(path)!r} holds no study (no metadata)")
        n_runs, cs = int(meta["n_runs"]), int(meta["chunk_size"])
        done = st.finished()
        needed = chunk_ranges(n_runs, cs)
        have = [(s, e) for s, e in needed if done.get(s) == e]
        if len(have) < len(needed) and not allow_partial:
            raise ParameterError(
                f"store = {str(path)!r} is incomplete: {len(have)} of {len(needed)} chunks finished; rerun the "
                "same study command to resume it, or read the finished chunks (montecarlo show --partial; "
                "load_study(allow_partial=True))"
            )
        parts = [st.read_chunk(s) for s, _ in have]
        idx = np.concatenate([np.arange(s, e) for s, e in have]) if have else np.zeros(0, dtype=np.int64)
        return StudyResult(
            arrays=_concat(parts),
            n_runs=n_runs,
            seed=int(meta["seed"]),
            chunk_size=cs,
            params=meta.get("params", {}),
            run_index=idx,
            compute_time=st.chunk_wall_time(),
            chunks_loaded=len(have),
            executor="store",
            complete=len(have) == len(needed),
            store=str(path),
        )
    finally:
        st.close()


# ------------------------------------------------------------------------------------- progress
def _progress_callback(progress):
    """The ``progress(done, total)`` callback of :func:`run_study`, or None (no report).

    The library does not print: the command line passes a rich progress bar's callback
    (``softlanding.cli.progress``). ``True``/``False`` are accepted for compatibility and report
    nothing.
    """
    if progress is None or isinstance(progress, (bool, np.bool_)):
        return None
    if not callable(progress):
        raise ParameterError(f"progress = {progress!r}: give a callable progress(done, total) or None")
    return progress


# ------------------------------------------------------------------------------------ execution
def _execute_chunk(task, start: int, stop: int, seed: int, numba_threads, params: dict):
    """Run one chunk (in whatever process or thread executes it); returns (start, stop, arrays, wall)."""
    t0 = time.perf_counter()
    previous = None
    if numba_threads is not None:
        import numba

        previous = numba.get_num_threads()
        numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        idx = np.arange(start, stop, dtype=np.int64)
        out = task(idx, run_seeds(seed, idx), **params)
    finally:
        if previous is not None:
            numba.set_num_threads(previous)  # the setting is per thread: leave the caller's as it was
    return start, stop, out, time.perf_counter() - t0


def _check_output(task, out, start: int, stop: int, keys) -> dict[str, np.ndarray]:
    name = _task_name(task)
    if not isinstance(out, Mapping) or not out:
        raise SimulationError(f"task {name} returned {type(out).__name__}; it must return a non-empty dict of arrays")
    arrays = {}
    for k, v in out.items():
        a = np.asarray(v)
        if a.dtype == object:
            raise SimulationError(f"task {name}: array {k!r} has dtype object; return numeric or boolean arrays")
        if a.ndim == 0 or a.shape[0] != stop - start:
            raise SimulationError(
                f"task {name}: array {k!r} has shape {a.shape}; its first axis must have one "
                f"row per run of the chunk ({stop - start})"
            )
        arrays[str(k)] = a
    if keys is not None and set(arrays) != set(keys):
        raise SimulationError(
            f"task {name}: chunk {start}-{stop} returned arrays {sorted(arrays)}, others returned "
            f"{sorted(keys)}; every chunk must return the same arrays"
        )
    return arrays


def _process_pool(n: int):
    import concurrent.futures as cf
    import multiprocessing as mp

    # spawn (not fork): forking a process whose OpenMP thread pool is running is unsafe
    return cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"))


def run_study(
    task: Callable,
    n_runs: int,
    seed: int,
    *,
    chunk_size: int = 2000,
    params: Mapping | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    local: str = "inline",
    local_workers: int | None = None,
    numba_threads: int | None = None,
    store: str | os.PathLike | None = None,
    progress: Callable[[int, int], None] | bool | None = None,
    description: Mapping | None = None,
) -> StudyResult:
    """Run ``n_runs`` independent seeded runs of ``task`` in chunks, locally or on dask.distributed.

    Parameters
    ----------
    task : callable
        Top-level (picklable) function ``task(chunk_indices, rng_seeds, **params) -> dict`` of
        arrays with one row per run of the chunk. ``rng_seeds`` is ``run_seeds(seed, chunk_indices)``.
    n_runs : int
        Number of runs (≥ 1).
    seed : int
        Study seed (≥ 0); run ``k`` draws from ``SeedSequence(seed, spawn_key=(k,))``.
    chunk_size : int
        Runs per chunk (≥ 1). Chunks are the unit of scheduling and of storage; results do not
        depend on it, nor on the executor.
    params : mapping, optional
        Keyword arguments of ``task`` (picklable; part of the study's identity in the store).
    workers : int, optional
        Start a dask ``LocalCluster`` of this many single-threaded worker processes.
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://host:8786``).
    client : distributed.Client, optional
        An existing dask client (takes precedence over ``workers``/``scheduler``).
    local : {"inline", "processes"}
        Without dask: run the chunks in this process (the compiled kernel's numba threads use all
        cores inside each chunk; the default, fastest here — see ``benchmarks/bench_montecarlo.py``)
        or in a pool of ``local_workers`` spawned processes (one numba thread each). A pool that
        would hold one process (``local_workers=1``, or a single chunk to compute) is not started:
        the chunks run in this process with one numba thread (``executor`` is then ``"inline"``).
    numba_threads : int, optional
        numba threads per chunk. Default: all cores inline, 1 in worker processes and dask workers.
    store : path, optional
        SQLite file; finished chunks are written as they arrive and reused by a rerun.
    progress : callable, optional
        ``progress(done, total)``, called with the runs finished (those read from the store
        included) before the first chunk and after every chunk; the library prints nothing (the
        command line passes a rich progress bar). ``True``/``False`` are accepted and report nothing.
    description : mapping, optional
        JSON-serializable description recorded in the store (default: derived from ``params``).

    Returns
    -------
    StudyResult

    Raises
    ------
    ParameterError
        Bad ``n_runs``/``seed``/``chunk_size``/executor options, or a store of another study.
    SimulationError
        A task that fails or returns malformed arrays (the message names the task and the chunk);
        chunks finished before the failure stay in the store.
    """
    if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or int(n_runs) < 1:
        raise ParameterError(f"n_runs = {n_runs!r}: give a positive integer number of runs")
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or int(chunk_size) < 1:
        raise ParameterError(f"chunk_size = {chunk_size!r}: give a positive integer")
    n_runs, chunk_size, seed = int(n_runs), int(chunk_size), _check_seed(seed)
    if not callable(task):
        raise ParameterError(
            f"task = {task!r} is not callable; give a top-level function task(indices, seeds, **params)"
        )
    if getattr(task, "__name__", "") == "<lambda>" or "<locals>" in getattr(task, "__qualname__", ""):
        raise ParameterError(
            f"task {_task_name(task)} is not a top-level function; define it at module level so "
            "worker processes can import it"
        )
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1):
        raise ParameterError(f"workers = {workers!r}: give a positive number of dask workers")
    if workers is not None and scheduler is not None:
        raise ParameterError("give either workers (a local dask cluster) or scheduler (an address), not both")
    if local not in ("inline", "processes"):
        raise ParameterError(f"local = {local!r}: use 'inline' or 'processes'")
    if local_workers is not None and (
        isinstance(local_workers, bool) or not isinstance(local_workers, (int, np.integer)) or local_workers < 1
    ):
        raise ParameterError(f"local_workers = {local_workers!r}: give a positive number of processes")
    if numba_threads is not None and (not isinstance(numba_threads, (int, np.integer)) or numba_threads < 1):
        raise ParameterError(f"numba_threads = {numba_threads!r}: give a positive integer")
    params = dict(params or {})
    t_start = time.perf_counter()
    fp = study_fingerprint(task, seed, chunk_size, params)
    needed = chunk_ranges(n_runs, chunk_size)
    st = StudyStore(store) if store is not None else None
    results: dict[int, dict[str, np.ndarray]] = {}
    loaded = 0
    keys = None
    try:
        if st is not None:
            meta = st.meta()
            desc = dict(description) if description is not None else _describe(params)
            if meta and meta.get("fingerprint") != fp:
                raise ParameterError(
                    f"store = {str(st.path)!r} holds another study ({_differences(meta, task, seed, chunk_size, desc)}); "
                    "use the options it was run with, or give another --store"
                )
            st.set_meta(
                fingerprint=fp,
                task=_task_name(task),
                seed=seed,
                chunk_size=chunk_size,
                n_runs=n_runs,
                params=desc,
                schema=SCHEMA_VERSION,
            )
            done = st.finished()
            for s, e in needed:
                if done.get(s) == e:
                    results[s] = st.read_chunk(s)
                    loaded += 1
            if results:
                keys = list(next(iter(results.values())))
        todo = [(s, e) for s, e in needed if s not in results]
        report = _progress_callback(progress)
        finished = sum(e - s for s, e in needed if s in results)
        if report is not None:
            report(finished, n_runs)
        executor = "inline"

        def accept(s, e, out, wall):
            nonlocal keys, finished
            arrays = _check_output(task, out, s, e, keys)
            keys = list(arrays) if keys is None else keys
            results[s] = arrays
            if st is not None:
                st.write_chunk(s, e, arrays, wall)
            finished += e - s
            if report is not None:
                report(finished, n_runs)

        if todo and (client is not None or workers is not None or scheduler is not None):
            executor = "dask"
            _run_dask(
                task,
                todo,
                seed,
                params,
                accept,
                client=client,
                workers=workers,
                scheduler=scheduler,
                numba_threads=1 if numba_threads is None else numba_threads,
            )
        elif todo and local == "processes" and min(local_workers or os.cpu_count() or 1, len(todo)) > 1:
            executor = "processes"
            n_proc = local_workers or os.cpu_count() or 1
            nt = 1 if numba_threads is None else numba_threads
            with _process_pool(n_proc) as pool:
                futs = [pool.submit(_execute_chunk, task, s, e, seed, nt, params) for s, e in todo]
                try:
                    import concurrent.futures as cf

                    for f in cf.as_completed(futs):
                        accept(*_result_or_raise(task, f))
                except BaseException:
                    for f in futs:
                        f.cancel()
                    raise
        else:
            # a pool of one process (one worker asked for, or one chunk left) would only add its
            # start-up (imports, the compiled kernels loaded again: seconds): run it here, with the
            # numba threads a worker process would have had
            nt = numba_threads if local == "inline" or numba_threads is not None else 1
            for s, e in todo:
                try:
                    out = _execute_chunk(task, s, e, seed, nt, params)
                except (ParameterError, SimulationError):
                    raise
                except Exception as exc:
                    if _caused_by_interrupt(exc):
                        raise KeyboardInterrupt from None
                    raise SimulationError(
                        f"task {_task_name(task)} failed on runs {s}-{e - 1}: {type(exc).__name__}: {exc}"
                    ) from exc
                accept(*out)
        order = [s for s, _ in needed]
        computed_runs = sum(e - s for s, e in todo)
        res = StudyResult(
            arrays=_concat([results[s] for s in order]),
            n_runs=n_runs,
            seed=seed,
            chunk_size=chunk_size,
            params=_describe(params) if description is None else dict(description),
            run_index=np.arange(n_runs),
            wall_time=time.perf_counter() - t_start,
            compute_time=st.chunk_wall_time() if st is not None else float("nan"),
            chunks_computed=len(todo),
            chunks_loaded=loaded,
            executor=executor if todo else "store",
            complete=True,
            store=None if st is None else str(st.path),
            computed_runs=computed_runs,
        )
        return res
    finally:
        if st is not None:
            st.close()


def _caused_by_interrupt(exc: BaseException) -> bool:
    """True if ``exc`` was caused by a KeyboardInterrupt somewhere down its chain.

    Ctrl-C inside compiled code surfaces as a chain of "SystemError: ... returned a result with
    an exception set" (numba's dispatcher, its unpickler), the KeyboardInterrupt at the bottom.
    """
    seen = set()
    x: BaseException | None = exc
    while x is not None and id(x) not in seen:
        if isinstance(x, KeyboardInterrupt):
            return True
        seen.add(id(x))
        x = x.__cause__ if x.__cause__ is not None else x.__context__
    return False


def _result_or_raise(task, fut):
    try:
        return fut.result()
    except (ParameterError, SimulationError):
        raise
    except Exception as exc:
        raise SimulationError(
            f"task {_task_name(task)} failed in a worker process: {type(exc).__name__}: {exc}"
        ) from exc


def _run_dask(task, todo, seed, params, accept, *, client, workers, scheduler, numba_threads):
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ParameterError(
            "dask.distributed is not installed; pip install 'softlanding[distributed]' or run "
            "without --workers/--scheduler"
        ) from None
    own_cluster = own_client = None
    try:
        if client is None:
            if scheduler is not None:
                try:
                    own_client = client = Client(scheduler, timeout="5s")
                except Exception as exc:  # OSError, TimeoutError, ValueError on a malformed address
                    raise ParameterError(
                        f"scheduler = {scheduler!r}: could not connect ({type(exc).__name__}: {exc}); "
                        "start one with `dask scheduler` and workers with `dask worker ADDRESS`, "
                        "or use --workers N for a local cluster"
                    ) from None
            else:
                own_cluster = LocalCluster(
                    n_workers=int(workers),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=40,
                )
                own_client = client = Client(own_cluster)
        # one future for the whole parameter dict (scattering the dict itself would use its keys,
        # "actuator", ..., as data keys shared by successive studies on the same client)
        p_fut = client.scatter([params], broadcast=True, hash=False)[0] if params else {}
        futs = [client.submit(_execute_chunk_dask, task, s, e, seed, numba_threads, p_fut, pure=False) for s, e in todo]
        try:
            for f in as_completed(futs):
                try:
                    out = f.result()
                except (ParameterError, SimulationError):
                    raise
                except Exception as exc:
                    raise SimulationError(
                        f"task {_task_name(task)} failed on a dask worker: {type(exc).__name__}: {exc}"
                    ) from exc
                accept(*out)
        except BaseException:
            client.cancel(futs)
            raise
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()


def _execute_chunk_dask(task, start, stop, seed, numba_threads, params):
    return _execute_chunk(task, start, stop, seed, numba_threads, params)


def _differences(meta: Mapping, task, seed: int, chunk_size: int, desc: Mapping) -> str:
    """What differs between a stored study and the requested one, named option by option."""
    out = []
    for name, stored, asked in (
        ("task", meta.get("task"), _task_name(task)),
        ("seed", meta.get("seed"), seed),
        ("chunk size", meta.get("chunk_size"), chunk_size),
    ):
        if stored != asked:
            out.append(f"{name} {stored!r} stored, {asked!r} asked")
    old = meta.get("params") or {}
    for k in sorted(set(old) | set(desc)):
        if old.get(k) != desc.get(k):
            a, b = json.dumps(old.get(k), default=str), json.dumps(desc.get(k), default=str)
            out.append(f"{k} {a[:60]} stored, {b[:60]} asked")
    return "; ".join(out[:4]) if out else "a parameter that is not described in the store differs"


def _describe(params: Mapping) -> dict:
    """JSON-friendly summary of task parameters for the store's metadata."""

    def one(v):
        if v is None or isinstance(v, (bool, int, str)):
            return v
        if isinstance(v, (float, np.floating)):
            return float(v) if math.isfinite(v) else str(v)
        if isinstance(v, np.integer):
            return int(v)
        if isinstance(v, np.ndarray):
            return f"array{v.shape} {v.dtype}"
        if isinstance(v, Mapping):
            return {str(k): one(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [one(x) for x in v]
        name = getattr(v, "name", None)
        return f"{type(v).__name__}({name})" if isinstance(name, str) else type(v).__name__

    return {str(k): one(v) for k, v in params.items()}


# ------------------------------------------------------------------------------ signal knots
def compress_signal(signal, tolerance: float):
    """Drop knots of a piecewise-linear signal while staying within ``tolerance`` of it everywhere.

    The compiled integrator never steps across a knot of the input, so a signal sampled every
    1 µs costs at least one step per sample (an 11 ms full-cycle current: 11,000 steps) whatever
    the dynamics need. This keeps a subset of the knots chosen by the Ramer-Douglas-Peucker
    recursion on the *vertical* distance: the linear interpolant of the kept knots differs from
    the original by at most ``tolerance`` at every original knot, and — both being linear between
    the original knots — therefore at every instant.

    Parameters
    ----------
    signal : Signal
        A ``"linear"`` signal (zero-order-hold signals are returned unchanged).
    tolerance : float
        Largest allowed deviation, in the signal's unit (V or A); 0 returns the signal unchanged.

    Returns
    -------
    Signal
    """
    from .signals import LINEAR, Signal

    tol = float(tolerance)
    if not (math.isfinite(tol) and tol >= 0.0):
        raise ParameterError(f"tolerance = {tolerance!r}: give a non-negative deviation in the signal's unit")
    if tol == 0.0 or signal.interpolation != LINEAR or signal.times.size <= 2:
        return signal
    t, v = signal.times, signal.values
    n = t.size
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        tt = t[i + 1 : j]
        line = v[i] + (v[j] - v[i]) * ((tt - t[i]) / (t[j] - t[i]))
        err = np.abs(v[i + 1 : j] - line)
        k = int(np.argmax(err))
        if err[k] > tol:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    desc = f"{signal.description} (knots within {tol:.3g} of the original)".strip()
    return Signal(t[keep], v[keep], LINEAR, signal.quantity, desc)


# ------------------------------------------------------------------------------ commutation task
@dataclass(frozen=True)
class Commutation:
    """One open-loop commutation applied to every perturbed actuator.

    Attributes
    ----------
    operation : {"making", "breaking"}
        Making starts at rest on z_max, de-energized (3.63); breaking at rest on z_min in the
        steady state of ``hold`` (a voltage [V] under voltage input — held current hold/R of the
        perturbed coil — or a current [A] under current input).
    times, values : ndarray
        Knots of the input signal (V or A) from t = 0.
    interpolation : {"previous", "linear"}
    t_end : float
        Simulated time [s] (the whole signal: contacts and bounces after the landing count).
    hold : float
        Holding value before t = 0 (breaking only).
    """

    operation: str
    times: np.ndarray
    values: np.ndarray
    interpolation: str
    t_end: float
    hold: float = 0.0

    @classmethod
    def from_signal(cls, operation: str, signal, t_end: float, hold: float = 0.0) -> "Commutation":
        from .simulate import as_signal

        if operation not in ("making", "breaking"):
            raise ParameterError(f"operation = {operation!r}: use making or breaking")
        if not (math.isfinite(t_end) and t_end > 0):
            raise ParameterError(f"t_end = {t_end!r} s: give a positive duration")
        s = as_signal(signal, t_end)
        return cls(
            operation,
            np.asarray(s.times, float),
            np.asarray(s.values, float),
            s.interpolation,
            float(t_end),
            float(hold),
        )


def commutation_task(
    indices,
    rng_seeds,
    *,
    actuator,
    commutations: Sequence[Commutation],
    input: str = "voltage",
    diode: bool = True,
    sigma_p: float = SIGMA_P_THESIS,
    sigma_temperature: float = 0.0,
    alpha_R: float = ALPHA_R_COPPER,
    rtol: float = 1e-7,
    max_contacts: int = 512,
    stored_contacts: int = 8,
    max_steps: int = 400_000,
    input_tolerance: float = 0.0,
) -> dict:
    """Monte Carlo task: the same open-loop input(s) applied to perturbed actuators (3.64)-(3.68).

    Each run draws one perturbed actuator (:func:`draw_parameters`) and simulates every
    commutation in ``commutations`` on it with the compiled batch kernel (RAM-FK, the six-mode
    automaton of Fig. 3.2 when ``diode``). A run ends once its armature rests on a stop past the
    signal's last knot and provably stays there (``layout.STOP_SETTLED``): the outputs are those of
    the run to ``t_end``.

    ``input_tolerance`` > 0 integrates a piecewise-linear input through its kinks, evaluating it at
    every stage of a step (``layout.INTERP_LINEAR_SMOOTH``): a step then ends only at the input's
    jumps, not at each of its knots, and the step-size control keeps the input's deviation over a
    step within ``input_tolerance`` × the signal's peak-to-peak range (an absolute tolerance on the
    input beside ``atol``; give the tolerance the signal was compressed with,
    :func:`compress_signal`). 0 (the default, which keeps the results of studies stored before) ends
    a step at every knot.

    Returns
    -------
    dict of arrays, one row per run, for each operation ``op``:
        ``op_status`` (kernel status, 0 = met tolerance), ``op_contact_velocity`` (the first
        ``stored_contacts`` impacts, NaN-padded) [m/s], ``op_n_contacts``,
        ``op_equivalent_velocity`` v_c,eq (3.68) over all impacts [m/s] (NaN without contact, or
        when a chattering run has more than ``max_contacts`` impacts: then ``op_contact_overflow``),
        ``op_bounced`` (more than one impact), ``op_landed`` (at rest on the target stop at the
        end), ``op_final_position`` [m]; and the drawn parameters ``param_<name>`` of (3.64) and
        ``param_R``.
    """
    from . import integrator
    from . import layout as L
    from .batch import steady_states_fk
    from .simulate import default_atol

    if input not in ("voltage", "current"):
        raise ParameterError(f"input = {input!r}: use voltage or current")
    if not (math.isfinite(input_tolerance) and 0.0 <= input_tolerance < 0.01):
        raise ParameterError(f"input_tolerance = {input_tolerance!r}: give a relative tolerance in [0, 0.01)")
    P = draw_parameters(actuator, rng_seeds, sigma_p=sigma_p, sigma_temperature=sigma_temperature, alpha_R=alpha_R)
    n = P.shape[0]
    atol = default_atol(actuator, rtol)
    m_nom = actuator.m_mov
    out: dict[str, np.ndarray] = {}
    kind = L.INPUT_VOLTAGE if input == "voltage" else L.INPUT_CURRENT
    for cm in commutations:
        op = cm.operation
        if op == "making":
            Y0 = np.zeros((n, 4))
            Y0[:, 0] = P[:, L.P_ZMAX]
            mech0 = np.full(n, L.MECH_UPPER, dtype=np.int64)
            target = P[:, L.P_ZMIN]
        else:
            hold_current = cm.hold / P[:, L.P_R] if input == "voltage" else np.full(n, cm.hold)
            Y0 = steady_states_fk(P, hold_current)
            mech0 = np.full(n, L.MECH_LOWER, dtype=np.int64)
            target = P[:, L.P_ZMAX]
        # the kernel picks the diode mode from the state and the input at t = 0 (q = 6 of (3.63)
        # when the de-energized coil sees no positive voltage): every run starts conducting
        atol_cm = atol
        if cm.interpolation != "linear":
            interp = L.INTERP_PREVIOUS
        elif input_tolerance > 0.0:
            interp = L.INTERP_LINEAR_SMOOTH
            atol_cm = np.append(atol, input_tolerance * max(float(np.ptp(cm.values)), 1e-300))
        else:
            interp = L.INTERP_LINEAR
        shared = L.kernel_input(
            model=L.MODEL_FK,
            input_kind=kind,
            p=P[0],
            times=cm.times,
            values=cm.values,
            interp=interp,
            t_end=float(cm.t_end),
            y0=Y0[0],
            mech0=int(mech0[0]),
            diode=bool(diode) and input == "voltage",
            rtol=float(rtol),
            atol=atol_cm,
            max_steps=int(max_steps),
            record=False,
            stop_at_rest=L.STOP_SETTLED,
        )
        res = integrator.integrate_rows(shared, P, Y0, mech0, max_contacts=int(max_contacts))
        C, nc, YF = res.contacts, res.n_contacts, res.final_state
        v = C[:, :, 2]
        with np.errstate(invalid="ignore"):
            veq = np.sqrt(P[:, L.P_M] / m_nom * np.nansum(v * v, axis=1))  # (3.68)
        veq[nc == 0] = np.nan
        overflow = nc > max_contacts
        veq[overflow] = np.nan  # impacts beyond max_contacts are not available: flag, never under-report
        out[f"{op}_status"] = res.status
        out[f"{op}_contact_velocity"] = np.ascontiguousarray(v[:, :stored_contacts])
        out[f"{op}_contact_overflow"] = overflow
        out[f"{op}_n_contacts"] = nc
        out[f"{op}_equivalent_velocity"] = veq
        out[f"{op}_bounced"] = nc > 1
        out[f"{op}_landed"] = (YF[:, 0] == target) & (YF[:, 1] == 0.0)
        out[f"{op}_final_position"] = YF[:, 0].copy()
    for nm in ("m_mov", "R", "z_min", "z_max", "k_sp", "z_sp", "c_f", "N", "R_c0", "phi_sat", "k_eddy"):
        out[f"param_{nm}"] = P[:, L.PARAMETER_INDEX[nm]].copy()
    return out


def summarize_commutations(result, operations=("making", "breaking")) -> dict:
    """Mean, quartiles and bounce fraction of v_c,eq per operation (runs that met the tolerance).

    Returns ``{op: {"runs", "failed_runs", "not_landed", "no_contact", "contact_overflow", "mean",
    "q25", "median", "q75", "bounce_fraction", "mean_no_bounce", "mean_bounce"}}``; velocities in
    m/s. ``runs`` counts all runs, ``failed_runs`` those that did not meet the integrator's
    tolerance (excluded); the statistics use the remaining runs with a finite v_c,eq.
    """
    out = {}
    for op in operations:
        key = f"{op}_equivalent_velocity"
        if key not in result:
            continue
        ok = result[f"{op}_status"] == 0
        veq = np.asarray(result[key])[ok]
        landed = np.asarray(result[f"{op}_landed"])[ok]
        bounced = np.asarray(result[f"{op}_bounced"])[ok]
        good = np.isfinite(veq)
        nc = np.asarray(result[f"{op}_n_contacts"])[ok]
        q = np.quantile(veq[good], [0.25, 0.5, 0.75]) if good.any() else [math.nan] * 3
        out[op] = {
            "runs": int(ok.size),
            "failed_runs": int((~ok).sum()),
            "not_landed": int((~landed).sum()),
            "no_contact": int((nc == 0).sum()),
            "contact_overflow": int((~good & (nc > 0)).sum()),
            "mean": float(veq[good].mean()) if good.any() else math.nan,
            "q25": float(q[0]),
            "median": float(q[1]),
            "q75": float(q[2]),
            "bounce_fraction": float(bounced[nc > 0].mean()) if (nc > 0).any() else math.nan,
            "mean_no_bounce": float(veq[good & ~bounced].mean()) if (good & ~bounced).any() else math.nan,
            "mean_bounce": float(veq[good & bounced].mean()) if (good & bounced).any() else math.nan,
        }
    return out
