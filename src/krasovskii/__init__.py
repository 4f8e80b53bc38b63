"""krasovskii: linear time-delay systems with distributed delays.

Stability, dissipativity and robust state-feedback synthesis by Liapunov-Krasovskii LMIs
(Feng & Nguang), each verdict checked against the characteristic roots and a simulation.

The top-level names are imported lazily, so that ``import krasovskii`` (and the command
line) starts fast and numpy is not imported before the command line has chosen its
thread settings.
"""

__version__ = "0.1.0"

from . import _compat

_compat.install()  # the deprecated flat paths (krasovskii.spectrum, ...) as aliases

_LAZY = {
    "KernelBasis": ("model.basis", "KernelBasis"),
    "DelaySystem": ("model.system", "DelaySystem"),
    "SupplyRate": ("model.supply", "SupplyRate"),
    "Uncertainty": ("model.uncertainty", "Uncertainty"),
    "analyze_stability": ("tasks.stability", "analyze_stability"),
    "StabilityTest": ("tasks.stability", "StabilityTest"),
    "analyze_dissipativity": ("tasks.dissipativity", "analyze_dissipativity"),
    "analyze_robust_dissipativity": ("tasks.dissipativity", "analyze_robust_dissipativity"),
    "synthesize": ("tasks.synthesis", "synthesize"),
    "spectrum": ("judges.spectrum", "spectrum"),
    "spectral_abscissa": ("judges.spectrum", "spectral_abscissa"),
    "spectral_verdict": ("judges.spectrum", "spectral_verdict"),
    "l2_gain": ("judges.frequency", "l2_gain"),
    "frequency_response": ("judges.frequency", "frequency_response"),
    "stability_intervals": ("tasks.sweep", "stability_intervals"),
    "stability_chart": ("studies.chart", "stability_chart"),
    "monte_carlo": ("studies.montecarlo", "monte_carlo"),
    "simulate": ("judges.simulation", "simulate"),
    "read_system_file": ("interface.files", "read_system_file"),
    "KrasovskiiError": ("errors", "KrasovskiiError"),
    "DimensionError": ("errors", "DimensionError"),
    "ValidationError": ("errors", "ValidationError"),
    "KernelError": ("errors", "KernelError"),
    "ExpressionError": ("errors", "ExpressionError"),
    "SystemFileError": ("errors", "SystemFileError"),
    "SolverFailure": ("errors", "SolverFailure"),
    "LimitError": ("limits", "LimitError"),
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name):
    if name in _LAZY:
        import importlib
        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(f".{mod}", __name__), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'krasovskii' has no attribute {name!r}")


def __dir__():
    return __all__
