"""krasovskii: linear time-delay systems with distributed delays.

Stability, dissipativity and robust state-feedback synthesis by Liapunov-Krasovskii LMIs
(Feng & Nguang), each verdict checked against the characteristic roots and a simulation.

This package is the one public surface::

    import krasovskii as kr

    f = kr.read_system_file(kr.example_path("example_4_1"))
    res = kr.analyze_stability(f.problem, 0.13, degree="auto", prove=True)

Every name a user needs is listed in ``__all__`` (the systems, bases, supply rates and
uncertainty; the tasks; the judges; the studies; the proofs; file reading and writing,
gain files included; python-control interop; plotting; the result classes; the errors and
the limits).  The modules behind them (``krasovskii.model``, ``.lmi``, ``.judges``,
``.proofs``, ``.tasks``, ``.studies``, ``.interface``) are the implementation: their
layout may change between releases, these names will not.

The names are imported lazily, on first use, so that ``import krasovskii`` (and the
command line) starts fast and numpy is not imported before the command line has chosen
its thread settings.
"""

__version__ = "0.1.0"

#: public name -> (module under ``krasovskii``, attribute; None: the module itself)
_LAZY = {
    # ---- the model: systems, kernel bases, supply rates, uncertainty
    "DelaySystem": ("model.system", "DelaySystem"),
    "system_from_kernels": ("model.system", "system_from_kernels"),
    "KernelBasis": ("model.basis", "KernelBasis"),
    "SupplyRate": ("model.supply", "SupplyRate"),
    "Uncertainty": ("model.uncertainty", "Uncertainty"),
    # ---- the problem and the options every task takes
    "Problem": ("tasks.options", "Problem"),
    "SolverOptions": ("tasks.options", "SolverOptions"),
    "SolverStats": ("lmi.solve.stats", "SolverStats"),
    "DegreePolicy": ("tasks.options", "DegreePolicy"),
    "ProofOptions": ("tasks.options", "ProofOptions"),
    "TuningOptions": ("tasks.options", "TuningOptions"),
    "StudyOptions": ("studies.options", "StudyOptions"),
    # ---- tasks: LMIs checked by the judges
    "analyze_stability": ("tasks.stability", "analyze_stability"),
    "StabilityTest": ("tasks.stability", "StabilityTest"),
    "analyze_dissipativity": ("tasks.dissipativity", "analyze_dissipativity"),
    "analyze_robust_dissipativity": ("tasks.dissipativity", "analyze_robust_dissipativity"),
    "synthesize": ("tasks.synthesis", "synthesize"),
    "stability_intervals": ("tasks.sweep", "stability_intervals"),
    "LMIJudge": ("tasks.sweep", "LMIJudge"),
    "SpectralJudge": ("tasks.sweep", "SpectralJudge"),
    "Judge": ("tasks.judge_protocol", "Judge"),
    "certify_windows": ("tasks.certify", "certify_windows"),
    "margin_hierarchy": ("tasks.hierarchy", "margin_hierarchy"),
    # ---- judges: characteristic roots, frequency response, simulation
    "spectrum": ("judges.spectrum", "spectrum"),
    "spectral_abscissa": ("judges.spectrum", "spectral_abscissa"),
    "spectral_verdict": ("judges.spectrum", "spectral_verdict"),
    "characteristic_matrix": ("judges.spectrum", "characteristic_matrix"),
    "validate_roots": ("judges.spectrum.validate", "validate_roots"),
    "transfer_function": ("judges.frequency", "transfer_function"),
    "l2_gain": ("judges.frequency", "l2_gain"),
    "frequency_response": ("judges.frequency", "frequency_response"),
    "simulate": ("judges.simulation", "simulate"),
    "IntegratorOptions": ("judges.simulation.options", "IntegratorOptions"),
    "l2_gain_estimate": ("judges.simulation", "l2_gain_estimate"),
    "worst_case_sinusoid": ("judges.simulation", "worst_case_sinusoid"),
    "disturbance_from_expressions": ("judges.simulation", "disturbance_from_expressions"),
    "pulse": ("interface.pulses", "pulse"),
    "staggered_pulses": ("interface.pulses", "staggered_pulses"),
    # ---- studies: many points on Dask
    "stability_chart": ("studies.chart", "stability_chart"),
    "monte_carlo": ("studies.montecarlo", "monte_carlo"),
    # ---- proofs: ball arithmetic on the exact model
    "prove_stability": ("proofs.verdict", "prove_stability"),
    "prove_instability": ("proofs.verdict", "prove_instability"),
    "prove_interval": ("proofs.interval", "prove_interval"),
    "prove_windows": ("proofs.interval", "prove_windows"),
    "prove_design": ("tasks.gain_proof", "prove_design"),
    "exact_system": ("proofs.exact", "exact_system"),
    "closed_loop_model": ("proofs.exact", "closed_loop_model"),
    # ---- files: system files, gain files, JSON
    "read_system_file": ("interface.files", "read_system_file"),
    "parse_system_text": ("interface.files", "parse_system_text"),
    "example_path": ("interface.files", "example_path"),
    "write_system_file": ("interface.system_writer", "write_system_file"),
    "system_toml": ("interface.system_writer", "system_toml"),
    "read_gain_file": ("interface.gain_file", "read_gain_file"),
    "write_gain_file": ("interface.gain_file", "write_gain_file"),
    "to_json": ("interface.files", "to_json"),
    # ---- interop: python-control
    "gain_as_statespace": ("interface.control", "gain_as_statespace"),
    # ---- plotting (matplotlib) and the paper's Section 4
    "plot_roots": ("interface.plot", "plot_roots"),
    "plot_sigma": ("interface.figures", "plot_sigma"),
    "plot_abscissa_chart": ("interface.figures", "plot_abscissa_chart"),
    "plot_disturbance_response": ("interface.figures", "plot_disturbance_response"),
    "plot_simulation": ("interface.figures", "plot_simulation"),
    "plot_chart": ("interface.chart_plot", "plot_chart"),
    "reproduce": ("interface.reproduce", "reproduce"),
    # ---- results
    "Verdict": ("tasks.results", "Verdict"),
    "AnalysisResult": ("tasks.results", "AnalysisResult"),
    "DissipativityResult": ("tasks.results", "DissipativityResult"),
    "SynthesisResult": ("tasks.results", "SynthesisResult"),
    "SweepResult": ("tasks.sweep", "SweepResult"),
    "CertifyResult": ("tasks.certify", "CertifyResult"),
    "HierarchyRow": ("tasks.hierarchy", "HierarchyRow"),
    "SpectrumResult": ("judges.spectrum", "SpectrumResult"),
    "SpectralVerdict": ("judges.spectrum", "SpectralVerdict"),
    "RootEnclosure": ("judges.spectrum.validate", "RootEnclosure"),
    "L2GainResult": ("judges.frequency", "L2GainResult"),
    "SimulationResult": ("judges.simulation", "SimulationResult"),
    "ChartRun": ("studies.chart", "ChartRun"),
    "MonteCarloResult": ("studies.montecarlo", "MonteCarloResult"),
    "StabilityProof": ("proofs.verdict", "StabilityProof"),
    "GainProof": ("proofs.verdict", "GainProof"),
    "IntervalProof": ("proofs.interval", "IntervalProof"),
    "SystemFile": ("interface.files", "SystemFile"),
    "GainFile": ("interface.gain_file", "GainFile"),
    "Report": ("interface.reproduce", "Report"),
    # ---- errors and limits
    "KrasovskiiError": ("errors", "KrasovskiiError"),
    "ValidationError": ("errors", "ValidationError"),
    "DimensionError": ("errors", "DimensionError"),
    "KernelError": ("errors", "KernelError"),
    "ExpressionError": ("errors", "ExpressionError"),
    "SystemFileError": ("errors", "SystemFileError"),
    "SolverFailure": ("errors", "SolverFailure"),
    "ResultError": ("errors", "ResultError"),
    "Status": ("status", "Status"),
    "NotProvable": ("proofs.exact", "NotProvable"),
    "LimitError": ("limits", "LimitError"),
    "limits": ("limits", None),
    "paper": ("paper", None),
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name):
    if name in _LAZY:
        import importlib
        mod, attr = _LAZY[name]
        module = importlib.import_module(f".{mod}", __name__)
        value = module if attr is None else getattr(module, attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'krasovskii' has no attribute {name!r}")


def __dir__():
    return __all__
