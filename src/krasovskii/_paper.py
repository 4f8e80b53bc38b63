"""The reference numbers of Feng & Nguang, Section 4, in one place.

Used by ``krasovskii reproduce`` and by the tests.  Values marked "paper" are printed in
the paper; values marked "independent" were computed independently of this library
(see ../shared/PAPER-NOTES.md) and are documented there.
"""

from __future__ import annotations

import math

__all__ = ["EXAMPLE_4_1", "EXAMPLE_4_2_1", "EXAMPLE_4_2_2", "exact_intervals_4_1", "CLASSIC_GKC",
           "exact_margin_gkc"]


def exact_intervals_4_1(count: int = 5):
    """Exact stability intervals of (69): where sin(12 r) > 0.948 (independent).

    The characteristic function at s = 0 is -0.395 + 5 sin(12 r)/12, so each boundary is a
    real root crossing zero; the intervals repeat with period pi/6.
    """
    a = math.asin(0.395 * 12 / 5)
    return [((a + 2 * math.pi * k) / 12, (math.pi - a + 2 * math.pi * k) / 12)
            for k in range(count)]


EXAMPLE_4_1 = {
    "file": "example_4_1",
    # paper, Section 4.1 / Table 2: the exact ends rounded inwards to 1e-4
    "intervals_paper": [(0.104, 0.1578), (0.6276, 0.6814), (1.1512, 1.205),
                        (1.6748, 1.7286), (2.1984, 2.2522)],
    "decision_variables_paper": 12,
    "sweep": (0.01, 2.6),
    # independent codes (PAPER-NOTES): rightmost root
    "abscissa": {0.13: -0.02208026, 0.3: 0.52054906},
}

EXAMPLE_4_2_1 = {
    "file": "example_4_2_1",
    "r": 1.0,
    "K_paper": [[1.7839, -6.3792]],
    "gamma_paper": 0.3468,
    "gamma_independent": 0.3467,  # Theorem 1, eta1 = 1, eta2 = eps = 0 (PAPER-NOTES)
    "closed_loop_abscissa_paper": -0.1606,
    "open_loop_abscissa_independent": 0.7128,
    "closed_loop_l2_gain_independent": 0.26778,  # with the paper's K, peak near w = 170
    "sigma_max_D2": 0.2677,
    # issue 8's prototype (orthonormal Legendre basis, Clarabel), independent of this code:
    # (33)+(49) analysis of the paper's K at Legendre degree d
    "analysis_gamma_prototype": {0: 0.2708, 1: 0.26815, 2: 0.26784},
}

EXAMPLE_4_2_2 = {
    "file": "example_4_2_2",
    "r": 1.0,
    "K_paper": [[3.2847, -16.7739]],
    "gamma_paper": 0.62,
    "gamma_independent": 0.621,
    "nominal_closed_loop_abscissa_paper": -0.1773,
    # issue 8 (its author's computation): sup over the admissible Delta of sigma_max of the
    # perturbed D2, the gain of every closed loop as w -> infinity, a floor for every K
    "robust_feedthrough_floor": 0.32958,
}


def exact_margin_gkc() -> float:
    """Exact delay margin of the classic benchmark of Gu, Kharitonov & Chen (independent).

    A1 = [[-2, 0], [0, -0.9]] and A2 = [[-1, 0], [-1, -1]] are lower triangular, so the
    characteristic function factors into (s + 2 + e^{-sr})(s + 0.9 + e^{-sr}); only the
    second factor has roots on the imaginary axis, s = +-i w with |i w + 0.9| = 1, i.e.
    w = sqrt(0.19), first at r* = (pi - arccos 0.9) / sqrt(0.19).
    """
    return (math.pi - math.acos(0.9)) / math.sqrt(0.19)


CLASSIC_GKC = {
    "file": "classic_gkc",
    # K. Gu, V. L. Kharitonov, J. Chen, Stability of Time-Delay Systems (Birkhauser 2003):
    # the benchmark; exact margin in closed form (independent, see exact_margin_gkc)
    "exact_margin": 6.1725813712,
    # the functional (20) with m = [1] (Jensen's inequality): the classic 4.47
    "margin_degree_0_literature": 4.47,
    # issue 8's prototype (orthonormal Legendre basis, Clarabel), independent of this code:
    # certified margin per Legendre degree
    "margins_prototype": {0: 4.472, 1: 6.0593, 2: 6.1689, 3: 6.17250, 4: 6.172580},
    "decision_variables_prototype": {4: 84},
}
