"""softlanding.plotting: a leaf of the package that never touches the user's matplotlib backend.

* The figure functions run under whatever backend the user selected (here the non-GUI ``svg``
  backend and a backend name that does not exist, both chosen before the call in a fresh
  process), leave ``matplotlib.get_backend()`` as it was, never import pyplot, and still write
  their files.
* The plotting modules import nothing of softlanding at run time but its exceptions; no library
  module selects a backend or imports pyplot; the domain layers do not import plotting at module
  level and control does not import the thesis studies.
* The figures draw the data they are given (line data read back from the axes).
"""

from __future__ import annotations

import ast
import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import softlanding
import softlanding.plotting as plotting
from softlanding.model import preset
from softlanding.sim import simulate

SRC = Path(softlanding.__file__).resolve().parent

# The "user" selects a backend, then calls SimulationResult.plot and a plotting function.
_USER_SCRIPT = r"""
import json, sys
import matplotlib
{select}
before = matplotlib.get_backend()
from softlanding.model import preset
from softlanding.plotting import plot_sampling_sweep
from softlanding.sim import simulate

res = simulate(preset("thesis-table-3.1"), 50.0, operation="making", t_end=5e-3)
fig = res.plot(sys.argv[1], title="user backend")
rows = [{{"sample_period": 1e-6, "v_c_eq_making": 0.01, "v_c_eq_breaking": 0.02}},
        {{"sample_period": 1e-5, "v_c_eq_making": 0.05, "v_c_eq_breaking": 0.08}}]
plot_sampling_sweep({{"rows": rows, "baseline": {{"making": -1.5, "breaking": 0.9}}}}, sys.argv[2])
print(json.dumps({{"before": before, "after": matplotlib.get_backend(), "rc": matplotlib.rcParams["backend"],
                  "pyplot_imported": "matplotlib.pyplot" in sys.modules, "figure": type(fig).__name__}}))
"""


def _run_user(select: str, tmp_path: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}  # the script's choice only
    env["PYTHONPATH"] = os.pathsep.join([str(SRC.parent), env.get("PYTHONPATH", "")])
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            _USER_SCRIPT.format(select=select),
            str(tmp_path / "sim.png"),
            str(tmp_path / "sweep.svg"),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    "select, backend",
    [
        ('matplotlib.use("svg")', "svg"),
        # a name that no module answers to: any attempt to load the backend would fail
        (
            'matplotlib.rcParams["backend"] = "module://softlanding_no_such_backend"',
            "module://softlanding_no_such_backend",
        ),
    ],
)
def test_figures_leave_the_users_backend_alone(select, backend, tmp_path):
    r = _run_user(select, tmp_path)
    assert r["before"] == backend
    assert r["after"] == backend and r["rc"] == backend
    assert not r["pyplot_imported"]
    assert r["figure"] == "Figure"
    png = (tmp_path / "sim.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 20_000
    assert (tmp_path / "sweep.svg").read_text().lstrip().startswith("<?xml")


# ------------------------------------------------------------------------------ import rules
def _imports(path: Path):
    """(node, inside ``if TYPE_CHECKING``, at module level) for every import of ``path``."""
    tree = ast.parse(path.read_text())
    out = []

    def visit(node, guarded, top):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                out.append((child, guarded, top))
            g = guarded or (isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test))
            visit(child, g, top and not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)))

    visit(tree, False, True)
    return out


def _target(path: Path, node) -> str:
    """Absolute dotted name of what ``node`` imports."""
    if isinstance(node, ast.Import):
        return ",".join(a.name for a in node.names)
    if node.level == 0:
        return node.module or ""
    package = list(path.relative_to(SRC.parent).with_suffix("").parts)[: -node.level]
    return ".".join(package + ([node.module] if node.module else []))


def test_plotting_imports_nothing_of_softlanding_at_run_time():
    files = sorted((SRC / "plotting").glob("*.py"))
    assert len(files) >= 8
    for path in files:
        for node, guarded, _ in _imports(path):
            name = _target(path, node)
            if name.startswith("softlanding") and not guarded:
                assert name.startswith("softlanding.plotting") or name == "softlanding.errors", (path.name, name)
            # annotations name the result classes of the layers below, never of thesis or cli
            assert not name.startswith(("softlanding.thesis", "softlanding.cli")), (path.name, name)


def test_importing_plotting_loads_no_other_layer():
    code = (
        "import sys, softlanding.plotting; print(sorted(m for m in sys.modules if m.startswith('softlanding')"
        " and not m.startswith('softlanding.plotting')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": str(SRC.parent)},
    )
    assert json.loads(out.stdout.replace("'", '"')) == ["softlanding", "softlanding.errors"]
    out = subprocess.run(
        [sys.executable, "-c", "import sys, softlanding.plotting; print('matplotlib' in sys.modules)"],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": str(SRC.parent)},
    )
    assert out.stdout.strip() == "False"  # matplotlib is imported by the first figure


def test_no_library_module_selects_a_backend_or_imports_pyplot():
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC)
        assert "matplotlib.use(" not in path.read_text(), rel
        for node, _, _ in _imports(path):
            name = _target(path, node)
            names = [a.name for a in node.names]
            assert "pyplot" not in name and not (name == "matplotlib" and "pyplot" in names), rel


def test_domain_layers_do_not_import_plotting_or_thesis():
    for path in [SRC / "sim" / "result.py", *sorted((SRC / "design").glob("*.py"))]:
        for node, _, top in _imports(path):
            if top:
                assert not _target(path, node).startswith("softlanding.plotting"), path.name
    for path in (SRC / "control").rglob("*.py"):
        for node, _, _ in _imports(path):
            assert not _target(path, node).startswith("softlanding.thesis"), path.name


def test_all_lists_every_public_figure_function():
    public = set()
    for name in ("base", "control", "design", "estimation", "identification", "montecarlo", "simulation"):
        mod = getattr(plotting, name)
        public |= {
            n
            for n, f in vars(mod).items()
            if inspect.isfunction(f) and f.__module__ == mod.__name__ and not n.startswith("_")
        }
    assert set(plotting.__all__) == public
    assert all(callable(getattr(plotting, n)) for n in plotting.__all__)


# ------------------------------------------------------------------------------ what is drawn
@pytest.fixture(scope="module")
def making():
    return simulate(preset("thesis-table-3.1"), 50.0, operation="making", t_end=5e-3)


def test_simulation_figure_draws_the_result(making, tmp_path):
    from matplotlib.figure import Figure

    fig = making.plot()
    assert isinstance(fig, Figure) and fig.canvas.manager is None  # no pyplot state
    axes = fig.axes
    assert len(axes) == 5
    t, z = axes[3].lines[0].get_data()
    np.testing.assert_array_equal(t, making.time * 1e3)
    np.testing.assert_array_equal(z, making.position * 1e3)
    marks = [ln for ln in axes[3].lines[1:] if ln.get_marker() == "x"]
    assert len(marks) == len(making.contacts) >= 1
    assert list(tmp_path.iterdir()) == []  # nothing written without a path
    p = tmp_path / "sub" / "making.pdf"
    assert making.plot(p) is not None and p.read_bytes().startswith(b"%PDF")


def test_model_responses_use_the_first_voltage(making):
    other = simulate(preset("thesis-table-3.1"), 40.0, operation="making", t_end=5e-3)
    fig = plotting.plot_model_responses({"fk": making, "ja": other}, title="two inputs")
    top = fig.axes[0]
    assert [ln.get_label() for ln in top.lines] == ["RAM-FK", "RAM-JA", "u / 100 V"]
    np.testing.assert_array_equal(top.lines[2].get_ydata(), making.voltage / 100.0)
    assert fig.texts[0].get_text() == "two inputs"


def test_save_figure_closes_only_pyplot_figures(tmp_path):
    code = r"""
import sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from softlanding.plotting import save_figure, subplots
fig, ax = plt.subplots()
ax.plot([0, 1], [1, 0])
save_figure(fig, sys.argv[1])
own, ax = subplots()
save_figure(own, sys.argv[2])
print(plt.get_fignums(), own.canvas.manager)
"""
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "a.png"), str(tmp_path / "b.png")],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(SRC.parent)},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["[]", "None"]
    assert (tmp_path / "a.png").stat().st_size > 1000 and (tmp_path / "b.png").stat().st_size > 1000


def test_running_cost_band_and_labels():
    mean = [4.0, 2.0, 1.0]
    s = {"making": {"mean": mean, "p25": [3.0, 1.5, 0.5], "p75": [5.0, 3.0, 2.0]}}
    s["breaking"] = s["making"]
    fig = plotting.plot_running_cost({"bo": s, "baseline": s, "d = 6": s}, title="t")
    ax = fig.axes[0]
    assert [ln.get_label() for ln in ax.lines] == ["R2R-BO", "optuna TPE", "d = 6"]
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), mean)
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), [1, 2, 3])
    assert ax.get_yscale() == "log" and ax.get_title() == "making t"


# ------------------------------------------------------------------------------ identification
def test_gap_fit_figure_draws_the_fitted_closed_form():
    from softlanding.identification.gap import fit_gap, gap_model
    from softlanding.identification.synthetic import generate_gap_table

    table = generate_gap_table()
    fit = fit_gap(table)
    fig = plotting.plot_gap_fit(table, fit)
    z = np.asarray(table.position)
    zz = np.linspace(z.min(), z.max(), 400)
    R, dR = gap_model(zz, **fit.parameters)  # (2.30), (2.32) evaluated here, not by the figure
    for ax, ref, scale in ((fig.axes[0], R, 1e-6), (fig.axes[1], dR, 1e-9)):
        x, y = ax.lines[1].get_data()
        np.testing.assert_array_equal(x, 1e3 * zz)
        np.testing.assert_allclose(y, scale * ref, rtol=1e-15)
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_ydata(), 1e-6 * np.asarray(table.reluctance))


@pytest.fixture(scope="module")
def fk_loop():
    """A noise-free RAM-FK record and a 'fit' that holds the generating parameters."""
    from softlanding.identification.core import CoreFit
    from softlanding.identification.flux import estimate_flux
    from softlanding.identification.synthetic import NO_NOISE, generate_core_record

    valve = preset("thesis-table-2.2")
    rec = generate_core_record(valve, "fk", periods=2, amplitudes=(2.0, 9.0), noise=NO_NOISE)
    truth = {"R_c0": valve.R_c0, "phi_sat": valve.phi_sat}
    fit = CoreFit(
        model="fk",
        parameters=truth,
        ci95={},
        std={},
        converged=True,
        at_bounds=[],
        message="",
        cost=0.0,
        errors={"wNRMSE_flux": 0.001, "wNRMSE_current": 0.002},
    )
    flux = estimate_flux(rec, N=valve.N)
    return valve, rec, fit, flux


def test_core_fit_loop_is_the_fitted_model_on_the_record(fk_loop):
    import dataclasses

    valve, rec, fit, flux = fk_loop
    # the fitted parameters replace the actuator's own core constants
    other = valve.with_overrides(R_c0=2.0 * valve.R_c0, phi_sat=0.8 * valve.phi_sat)
    loop = fit.loop(rec, other, flux=flux)
    stride = int(round(1e-4 / rec.sample_period))  # the evaluation grid of CoreProblem: 0.1 ms
    np.testing.assert_array_equal(loop["record_current"], flux.current[::stride])
    np.testing.assert_array_equal(loop["record_flux"], flux.flux[::stride])
    # the generating model simulated again reproduces the noise-free truth on those samples
    # (measured: 2.7e-9 of the peak flux, 6.2e-9 of the peak current: the integrators' tolerances)
    for key, truth in (("model_flux", rec.truth["flux"]), ("model_current", rec.truth["current"])):
        ref = np.asarray(truth)[::stride]
        assert np.max(np.abs(loop[key] - ref)) < 1e-7 * np.max(np.abs(ref)), key
    # a failed fit draws its last iterate
    failed = dataclasses.replace(fit, parameters=None, last_iterate=dict(fit.parameters))
    np.testing.assert_array_equal(failed.loop(rec, other, flux=flux)["model_flux"], loop["model_flux"])


def test_hysteresis_loops_figure(fk_loop, tmp_path):
    valve, rec, fit, flux = fk_loop
    loop = fit.loop(rec, valve, flux=flux)
    p = tmp_path / "loops.png"
    fig = plotting.plot_hysteresis_loops({"fk": fit}, {"fk": loop}, p, title="noise-free FK record")
    assert p.stat().st_size > 10_000
    ax = fig.axes[0]
    np.testing.assert_array_equal(ax.lines[1].get_xdata(), loop["model_current"])
    np.testing.assert_array_equal(ax.lines[1].get_ydata(), 1e6 * loop["model_flux"])
    assert ax.get_title() == "RAM-FK: wNRMSE φ 0.10 %, ι 0.20 %"


# ------------------------------------------------------------------------------------ ax=
def test_every_plot_function_draws_into_the_callers_axes_when_asked():
    names = [n for n in plotting.__all__ if n.startswith("plot_") and n != "plot_image"]
    missing = [n for n in names if "ax" not in inspect.signature(getattr(plotting, n)).parameters]
    assert not missing, f"plot functions without ax=: {missing}"


def test_axes_for_takes_the_callers_axes_and_refuses_a_wrong_count():
    from matplotlib.figure import Figure

    from softlanding.errors import ParameterError

    fig = Figure()
    grid = fig.subplots(2, 3)
    got_fig, axes = plotting.axes_for(2, 3, ax=grid)
    assert got_fig is fig and axes.shape == (2, 3) and axes[1, 2] is grid[1, 2]
    got_fig, one = plotting.axes_for(ax=grid[0, 0])
    assert got_fig is fig and one is grid[0, 0]
    _, row = plotting.axes_for(1, 3, ax=list(grid[0]))
    assert row.shape == (3,)
    with pytest.raises(ParameterError, match="ax: this plot draws 5 x 1"):
        plotting.axes_for(5, 1, ax=grid)
    with pytest.raises(ParameterError, match="ax"):
        plotting.axes_for(ax="not axes")


def test_plot_simulation_composes_into_a_larger_figure():
    from matplotlib.figure import Figure

    r = simulate(preset("thesis-table-3.1"), 50.0, operation="making")
    fig = Figure(figsize=(12, 10))
    grid = fig.subplots(5, 2)
    out = plotting.plot_simulation([r], ax=grid[:, 0])  # the left column; the right one stays the caller's
    assert out is fig
    assert all(len(a.lines) > 0 for a in grid[:, 0]) and all(len(a.lines) == 0 for a in grid[:, 1])
