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
the limits).  The modules behind them (``krasovskii._model``, ``._lmi``, ``._judges``,
``._proofs``, ``._tasks``, ``._studies``, ``._interface``) are private by name: they are
the implementation, their layout may change between releases, these names will not.

The names are imported lazily, on first use, so that ``import krasovskii`` (and the
command line) starts fast and numpy is not imported before the command line has chosen
its thread settings.
"""

__version__ = "0.1.0"

#: public name -> (module under ``krasovskii``, attribute; None: the module itself)
_LAZY = {
    # ---- the model: systems, kernel bases, supply rates, uncertainty
    "DelaySystem": ("_model.system", "DelaySystem"),
    "system_from_kernels": ("_model.system", "system_from_kernels"),
    "KernelBasis": ("_model.basis", "KernelBasis"),
    "DelayTerm": ("_model.delays", "DelayTerm"),
    "KernelSegment": ("_model.delays", "KernelSegment"),
    "Lag": ("_model.delays", "Lag"),
    "UnsupportedModelError": ("_model.delays", "UnsupportedModelError"),
    "SupplyRate": ("_model.supply", "SupplyRate"),
    "Uncertainty": ("_model.uncertainty", "Uncertainty"),
    "Measurement": ("_model.measurement", "Measurement"),
    # ---- the problem and the options every task takes
    "Problem": ("_tasks.options", "Problem"),
    "SolverOptions": ("_tasks.options", "SolverOptions"),
    "SolverStats": ("_lmi.solve.stats", "SolverStats"),
    "DegreePolicy": ("_tasks.options", "DegreePolicy"),
    "ProofOptions": ("_tasks.options", "ProofOptions"),
    "TuningOptions": ("_tasks.options", "TuningOptions"),
    "StudyOptions": ("_studies.options", "StudyOptions"),
    # ---- tasks: LMIs checked by the judges
    "analyze_stability": ("_tasks.stability", "analyze_stability"),
    "StabilityTest": ("_tasks.stability", "StabilityTest"),
    "analyze_dissipativity": ("_tasks.dissipativity", "analyze_dissipativity"),
    "analyze_robust_dissipativity": ("_tasks.dissipativity", "analyze_robust_dissipativity"),
    "synthesize": ("_tasks.synthesis", "synthesize"),
    "metered": ("_tasks.meter", "metered"),
    "design_estimator": ("_tasks.estimator", "design_estimator"),
    "estimator_error_system": ("_tasks.estimator", "error_system"),
    "design_output_feedback": ("_tasks.output_feedback", "design_output_feedback"),
    "observer_loop": ("_tasks.output_feedback", "observer_loop"),
    "analyze_h2": ("_tasks.h2", "analyze_h2"),
    "synthesize_h2": ("_tasks.h2", "synthesize_h2"),
    "stability_intervals": ("_tasks.sweep", "stability_intervals"),
    "LMIJudge": ("_tasks.sweep", "LMIJudge"),
    "SpectralJudge": ("_tasks.sweep", "SpectralJudge"),
    "Judge": ("_tasks.judge_protocol", "Judge"),
    "certify_windows": ("_tasks.certify", "certify_windows"),
    "margin_hierarchy": ("_tasks.hierarchy", "margin_hierarchy"),
    # ---- judges: characteristic roots, frequency response, simulation
    "spectrum": ("_judges.spectrum", "spectrum"),
    "spectral_abscissa": ("_judges.spectrum", "spectral_abscissa"),
    "spectral_verdict": ("_judges.spectrum", "spectral_verdict"),
    "characteristic_matrix": ("_judges.spectrum", "characteristic_matrix"),
    "validate_roots": ("_judges.spectrum.validate", "validate_roots"),
    "transfer_function": ("_judges.frequency", "transfer_function"),
    "l2_gain": ("_judges.frequency", "l2_gain"),
    "h2_norm": ("_judges.frequency.h2", "h2_norm"),
    "H2NormResult": ("_judges.frequency.h2", "H2NormResult"),
    "H2BoundResult": ("_tasks.h2", "H2BoundResult"),
    "H2SynthesisResult": ("_tasks.h2", "H2SynthesisResult"),
    "frequency_response": ("_judges.frequency", "frequency_response"),
    "simulate": ("_judges.simulation", "simulate"),
    "IntegratorOptions": ("_judges.simulation.options", "IntegratorOptions"),
    "l2_gain_estimate": ("_judges.simulation", "l2_gain_estimate"),
    "worst_case_sinusoid": ("_judges.simulation", "worst_case_sinusoid"),
    "disturbance_from_expressions": ("_judges.simulation", "disturbance_from_expressions"),
    "pulse": ("_interface.pulses", "pulse"),
    "staggered_pulses": ("_interface.pulses", "staggered_pulses"),
    # ---- studies: many points on Dask
    "stability_chart": ("_studies.chart", "stability_chart"),
    "monte_carlo": ("_studies.montecarlo", "monte_carlo"),
    # ---- proofs: ball arithmetic on the exact model
    "prove_stability": ("_proofs.verdict", "prove_stability"),
    "prove_instability": ("_proofs.verdict", "prove_instability"),
    "prove_interval": ("_proofs.interval", "prove_interval"),
    "prove_windows": ("_proofs.interval", "prove_windows"),
    "prove_design": ("_tasks.design_proof", "prove_design"),
    "exact_system": ("_proofs.exact", "exact_system"),
    "closed_loop_model": ("_proofs.exact", "closed_loop_model"),
    # ---- files: system files, gain files, JSON
    "read_system_file": ("_interface.files", "read_system_file"),
    "parse_system_text": ("_interface.files", "parse_system_text"),
    "example_path": ("_interface.files", "example_path"),
    "write_system_file": ("_interface.system_writer", "write_system_file"),
    "system_toml": ("_interface.system_writer", "system_toml"),
    "read_gain_file": ("_interface.gain_file", "read_gain_file"),
    "write_gain_file": ("_interface.gain_file", "write_gain_file"),
    "to_json": ("_interface.files", "to_json"),
    # ---- interop: python-control
    "gain_as_statespace": ("_interface.control", "gain_as_statespace"),
    # ---- plotting (matplotlib) and the paper's Section 4
    "plot_roots": ("_interface.plot", "plot_roots"),
    "plot_sigma": ("_interface.plot", "plot_sigma"),
    "sigma_figure": ("_interface.figures", "sigma_figure"),
    "plot_abscissa_chart": ("_interface.figures", "plot_abscissa_chart"),
    "plot_disturbance_response": ("_interface.figures", "plot_disturbance_response"),
    "plot_simulation": ("_interface.plot", "plot_simulation"),
    "plot_h2": ("_interface.plot", "plot_h2"),
    "plot_estimate": ("_interface.plot", "plot_estimate"),
    "plot_chart": ("_interface.chart_plot", "plot_chart"),
    "reproduce": ("_interface.reproduce", "reproduce"),
    # ---- results
    "Verdict": ("_tasks.results", "Verdict"),
    "AnalysisResult": ("_tasks.results", "AnalysisResult"),
    "DissipativityResult": ("_tasks.results", "DissipativityResult"),
    "SynthesisResult": ("_tasks.results", "SynthesisResult"),
    "EstimatorResult": ("_tasks.estimator", "EstimatorResult"),
    "OutputFeedbackResult": ("_tasks.output_feedback", "OutputFeedbackResult"),
    "SweepResult": ("_tasks.sweep", "SweepResult"),
    "CertifyResult": ("_tasks.certify", "CertifyResult"),
    "HierarchyRow": ("_tasks.hierarchy", "HierarchyRow"),
    "SpectrumResult": ("_judges.spectrum", "SpectrumResult"),
    "SpectralVerdict": ("_judges.spectrum", "SpectralVerdict"),
    "RootEnclosure": ("_judges.spectrum.validate", "RootEnclosure"),
    "L2GainResult": ("_judges.frequency", "L2GainResult"),
    "SimulationResult": ("_judges.simulation", "SimulationResult"),
    "ChartRun": ("_studies.chart", "ChartRun"),
    "MonteCarloResult": ("_studies.montecarlo", "MonteCarloResult"),
    "StabilityProof": ("_proofs.verdict", "StabilityProof"),
    "GainProof": ("_proofs.verdict", "GainProof"),
    "IntervalProof": ("_proofs.interval", "IntervalProof"),
    "SystemFile": ("_interface.files", "SystemFile"),
    "GainFile": ("_interface.gain_file", "GainFile"),
    "Report": ("_interface.reproduce", "Report"),
    # ---- errors and limits
    "KrasovskiiError": ("_errors", "KrasovskiiError"),
    "ValidationError": ("_errors", "ValidationError"),
    "DimensionError": ("_errors", "DimensionError"),
    "KernelError": ("_errors", "KernelError"),
    "ExpressionError": ("_errors", "ExpressionError"),
    "SystemFileError": ("_errors", "SystemFileError"),
    "SolverFailure": ("_errors", "SolverFailure"),
    "ResultError": ("_errors", "ResultError"),
    "ApproximationWarning": ("_errors", "ApproximationWarning"),
    "Status": ("_status", "Status"),
    "NotProvable": ("_proofs.exact", "NotProvable"),
    "LimitError": ("_limits", "LimitError"),
    "limits": ("_limits", None),
    "paper": ("_paper", None),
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
