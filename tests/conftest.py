"""Shared fixtures: the shipped examples of Feng & Nguang, Section 4; and the ``slow`` mark.

The systems are immutable (frozen dataclasses, read-only arrays), so one copy per
session is safe to share.

Markers (registered in pyproject.toml): ``dask``, ``plot`` and ``proofs`` are set in the
test modules (``pytestmark``) and on single tests; ``slow`` is set here, from
:data:`SLOW`, the tests measured over about 3 s on a 2-core machine
(``python -m pytest --durations=60``), so that one list says what the fast lane
``python -m pytest -m "not slow and not dask"`` leaves out.  Every test still runs in CI.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from krasovskii import example_path, read_system_file

#: ``file`` (every test of it) or ``file::test function`` (every parametrization)
SLOW = {
    "test_readme_shell.py",                 # every README shell line in a fresh clone
    "test_report.py",                       # one `reproduce --report` for the module
    "test_docs.py::test_page_snippets_run_without_deprecation_warnings",
    "test_review_regressions.py::test_abscissa_is_not_reported_stable_when_the_size_cap_is_hit",
    "test_judges_limits.py::test_large_scalar_delayed_gain_within_the_entry_limit",
    "test_judges_limits.py::test_stable_only_when_complete_and_no_runtime_warning",
    "test_judges_limits.py::test_scalar_verdicts_agree_with_lambert_w",
    "test_synthesis.py::test_robust_design_holds_for_sampled_boundary_uncertainty",
    "test_synthesis.py::test_sector_design_and_infeasible_status",
    "test_thread_safety.py::test_2000_lmi_verdicts_on_four_threads_equal_the_serial_ones",
    "test_degree.py::test_block_multipliers_and_robust_floor_example_4_2_2",
    "test_validated_roots.py::test_no_validated_root_is_spurious",
    "test_cli_synthesis.py::test_synthesize_robust_and_table",
    "test_cli_usability.py::test_sweep_plot_is_the_abscissa_chart_with_the_degree",
    "test_cli_usability.py::test_sweep_plot_with_degree_auto_names_the_degrees_used",
    "test_model_limits.py::test_fuzz_system_files_give_answers_or_one_line_errors",
    "test_proof_intervals.py::test_the_five_windows_of_example_4_1_are_proved",
    "test_examples.py::test_example_4_2_forms_agree",
    "test_examples.py::test_example_4_1_forms_agree",
    "test_stability.py::test_lmi_feasible_implies_negative_spectral_abscissa",
    "test_proofs.py::test_the_designed_gamma_is_proved_an_upper_bound",
    "test_certify.py::test_classic_needs_a_degree_and_a_cap_reports_the_best_reached",
    "test_spectrum.py::test_no_spurious_roots_at_minus_eig_M",
    "test_figures.py::test_response_with_band_of_sampled_deltas",
    "test_cli_closed_loop.py::test_save_then_gain_file_everywhere",
    "test_fuzz_cli.py::test_generated_files_and_command_lines",
    "test_studies_chart.py::test_a_killed_run_resumes_to_the_identical_dataset",
    "test_studies_chart.py::test_example_4_1_column_changes_sign_at_the_ten_exact_ends",
    "test_studies_cluster.py::test_worker_processes_bind_localhost_and_give_the_serial_chart",
    # the soundness suites' long cases (their quick families stay in the fast lane)
    "test_soundness_windows.py::test_c3_certify_and_sweeps",
    "test_soundness_solve.py::test_the_cli_with_scs_at_n4_degree2_gives_the_default_verdicts",
    "test_soundness_solve.py::test_every_certified_random_design_is_right_and_a_failure_is_a_status",
    "test_soundness_solve.py::test_the_margin_threshold_is_relative_and_held_to_the_solvers_accuracy",
    "test_soundness_solve.py::test_every_installed_engine_gives_the_default_verdict_at_n4_degree2",
    "test_soundness_solve.py::test_a_program_scaled_by_1e6_gets_the_same_verdict",
    "test_soundness_model.py::test_closed_bases_are_accepted_and_reproduce_their_functions",
    "test_multi_delay_lmi.py::test_two_delay_margin_converges_to_the_true_one",
    "test_estimator.py::test_tuning_and_degree_can_only_lower_gamma",
    "test_multi_delay_lmi.py::test_synthesis_tuning_improves_gamma",
    "test_cli_interrupt.py",                # Ctrl-C to chart --processes, twice (~14 s)
    "test_several_delays_examples.py::test_the_typed_two_delay_windows_hold_to_their_printed_digits",
    "test_several_delays_examples.py::test_the_lmis_never_certify_an_unstable_delay",
    "test_several_delays_examples.py::test_lmi_sweeps_of_two_delays_reach_the_first_window_end",
    "test_multi_delay_proofs.py::test_certify_two_segments_proves_inside_the_true_windows",
    "test_docs_commands.py::test_every_command_a_page_shows_runs_from_a_fresh_folder",
    "test_documented_numbers.py::test_every_documented_number_is_a_fresh_runs",  # reproduce
    "test_documented_numbers.py::test_the_claims_beside_the_numbers_hold",
    "test_h2.py::test_distributed_kernel_against_simulated_impulse_responses",
    "test_h2.py::test_several_delays_against_mpmath_quadrature",
    "test_h2_lmi.py::test_h2_design_with_tuning_at_degree_0",
    "test_search_budget.py::test_422_robust_tuned_auto_within_budget",  # ~10 s
    "test_estimator_plots.py::test_output_feedback_plot_from_the_cli",  # the 4.2.1 design
    "test_studies_placement.py::test_serial_threads_and_processes_give_the_same_chart",
    "test_studies_placement.py::test_auto_starts_the_worker_processes_it_chose",
    "test_soundness_structure.py::test_hidden_blocks_decide_as_the_whole_program",  # ~15 s
    "test_soundness_structure.py::test_identical_agents_on_a_directed_ring",
    "test_performance_page.py::test_typed_design_gammas_are_a_fresh_runs",  # ~18 s
}


def pytest_collection_modifyitems(config, items):
    slow = pytest.mark.slow
    for item in items:
        name = Path(str(item.fspath)).name
        func = getattr(item, "originalname", None) or item.name.split("[")[0]
        if name in SLOW or f"{name}::{func}" in SLOW:
            item.add_marker(slow)


@pytest.fixture(scope="session")
def ex41_system():
    """Example 4.1, eq (69)-(70): x' = 0.395 x - 5 int cos(12 tau) x(t + tau) dtau."""
    return read_system_file(example_path("example_4_1")).system


@pytest.fixture(scope="session")
def ex421_system():
    """Example 4.2.1, eqs (71)-(73)."""
    return read_system_file(example_path("example_4_2_1")).system


@pytest.fixture(scope="session")
def ex422_file():
    """Example 4.2.2: the SystemFile (``.system``, ``.uncertainty``, ``.supply``, ``.delay``)."""
    return read_system_file(example_path("example_4_2_2"))


@pytest.fixture(scope="session")
def dask_client():
    """One small embedded cluster (the default of krasovskii._studies: in-process, threads,
    localhost only) shared by the tests that run on Dask; started on first use."""
    from distributed import Client

    from krasovskii._studies.cluster import embedded_cluster
    cluster = embedded_cluster()
    client = Client(cluster, set_as_default=False)
    yield client
    client.close()
    cluster.close()
