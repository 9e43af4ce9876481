"""The public API: ``import softlanding as sl`` and every subpackage's ``__all__``."""

import importlib
import subprocess
import sys

import pytest

import softlanding as sl

SUBPACKAGES = [
    "softlanding.model",
    "softlanding.records",
    "softlanding.sim",
    "softlanding.design",
    "softlanding.control",
    "softlanding.control.search",
    "softlanding.estimation",
    "softlanding.identification",
    "softlanding.plotting",
    "softlanding.thesis",
    "softlanding.cli",
]


def test_first_simulation_from_the_top_level():
    result = sl.simulate(sl.preset("thesis-table-3.1"), 50.0)
    assert isinstance(result, sl.SimulationResult)
    first = result.contacts[0]
    assert isinstance(first, sl.Contact) and first.velocity < 0.0  # a making operation closes
    # the same function as the sim package's, not a copy
    from softlanding.sim import simulate

    assert sl.simulate is simulate


def test_top_level_errors_are_the_library_errors():
    with pytest.raises(sl.ParameterError):
        sl.preset("no-such-valve")
    assert issubclass(sl.RecordError, sl.SignalError) and issubclass(sl.SignalError, sl.SoftlandingError)
    assert sl.__version__.count(".") == 2


@pytest.mark.parametrize("module", ["softlanding", *SUBPACKAGES])
def test_every_name_in_all_exists(module):
    mod = importlib.import_module(module)
    names = getattr(mod, "__all__", None)
    assert names, f"{module} has no __all__"
    assert len(names) == len(set(names)), f"{module}.__all__ lists a name twice"

    def defined(name):  # a name of the module, or a submodule that __all__ lists (softlanding.thesis)
        if hasattr(mod, name):
            return True
        try:
            importlib.import_module(f"{module}.{name}")
        except ImportError:
            return False
        return True

    missing = [n for n in names if not defined(n)]
    assert not missing, f"{module}.__all__ names what it does not define: {missing}"


def test_unknown_top_level_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        sl.simulat  # noqa: B018


def test_importing_softlanding_loads_no_numerics():
    """The public names load on first use: `import softlanding` (and the CLI's start-up) stays cheap."""
    code = "import sys, softlanding; print(sorted(m for m in ('numba', 'scipy', 'matplotlib') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_control_exports_the_run_to_run_loop():
    import softlanding.control as control

    for name in (
        "R2RLoop",
        "SimulatedPlant",
        "ExternalPlant",
        "Plant",
        "Session",
        "make_search",
        "SEARCHES",
        "CurrentParametrization",
        "MotionReference",
        "reduce_dimension",
        "RamJaFeedforward",
        "SlidingModeController",
    ):
        assert name in control.__all__, name
