"""``krasovskii certify``: windows by the roots, each proved by the LMIs at the smallest degree."""

import json

import numpy as np

from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._paper import CLASSIC_GKC, exact_intervals_4_1, exact_margin_gkc
from krasovskii._tasks.certify import certify_windows


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_example_4_1_windows_are_certified_at_degree_0(capsys):
    code, out, err = _cli(capsys, "certify", str(example_path("example_4_1")), "--from", "0.05",
                          "--to", "0.7", "--tol", "1e-5", "--json", "--grid", "66")
    assert code == 0, err
    d = json.loads(out)
    assert len(d["windows"]) == 2
    for w, exact in zip(d["windows"], exact_intervals_4_1(2)):
        assert set(w) >= {"spectral", "certified", "degree", "decision_variables", "time_s"}
        assert np.allclose(w["spectral"], exact, atol=1e-5)
        assert w["degree"] == 0 and w["decision_variables"] == 12
        assert w["certified"][0] - w["spectral"][0] <= 1e-5 and w["spectral"][1] - w["certified"][1] <= 1e-5
        assert exact[0] < w["certified"][0] < w["certified"][1] < exact[1]  # proofs stay inside


def test_classic_needs_a_degree_and_a_cap_reports_the_best_reached():
    s = read_system_file(example_path("classic_gkc")).system
    (w,) = certify_windows(s, 4.0, 6.3, tol=1e-3, max_degree=3, grid=24).windows
    assert abs(w["spectral"][1] - exact_margin_gkc()) < 1e-3
    assert w["agrees"] and w["degree"] == 3 and w["degrees_tried"] == [0, 1, 2, 3]
    assert exact_margin_gkc() - 1e-3 < w["certified"][1] < exact_margin_gkc()
    (best,) = certify_windows(s, 4.0, 6.3, tol=1e-3, max_degree=2, grid=24).windows
    assert not best["agrees"] and best["degree"] == 2 and abs(best["certified"][1] - CLASSIC_GKC["margins_prototype"][2]) < 1e-3
    capped = certify_windows(s, 4.6, 6.3, tol=1e-3, max_degree=0, grid=18).windows[0]
    assert capped["certified"] is None and not capped["agrees"] and capped["degree"] == 0
    assert "not certified" in str(certify_windows(s, 4.6, 6.3, tol=1e-3, max_degree=0, grid=18))
