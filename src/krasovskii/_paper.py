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


# ------------------------------------------------------------------ several delays (issue 17)
# The reference numbers of the multi-delay examples shipped in krasovskii/examples.  Closed
# forms are functions here (pure math, nothing of the library); the others were computed with
# mpmath (30 digits) on the exact characteristic function, the number of roots in the right
# half plane counted by the argument principle on a rectangle that holds every such root (an
# a-priori bound on |s|), on a grid of r (step 0.001) and again by numpy on the same grid,
# each crossing then refined by mpmath.findroot on Delta(i w; r) = 0 (independent of this
# library; the tests re-check Delta = 0 at every crossing and the root counts between them).
__all__ += ["PIETOOLS_C", "TWO_DELAYS", "exact_windows_two_delays", "DELAYED_INPUT",
            "exact_margin_delayed_input", "TWO_SEGMENTS"]


PIETOOLS_C = {
    # PIETOOLS' DDE library, Example C: x' = -2x + b x(t-1) - x(t-2), delays fixed numbers
    "file": "pietools_c",
    "b": 2.99,
    # Delta(0) = 3 - b: a real root crosses at b = 3 exactly (closed form), and no root is in
    # Re s >= 0 at b = 2.99 or 2.5 (argument principle, mpmath)
    "margin_b": 3.0,
    # the rightmost root at b = 2.99 (real; no other root in Re s > -0.006: argument
    # principle) and the positive real root at b = 3.01 (mpmath.findroot, 30 digits)
    "rightmost_root": {2.99: -0.0050316039292482752, 3.01: 0.0049690941414911004},
}


def exact_windows_two_delays(k: float = 0.8, w0: float = 2.0, a: float = 1.0,
                             b: float = 1.72, r_max: float = 5.0):
    """Exact stability windows in r of ``two_delays.toml`` (closed form, independent).

    Delta(s) = (s^2 + k s e^{-s r} + w0^2)(s + a + b e^{-s r/2}).  The first factor (stable
    at r = 0) has roots i w on the axis only at w+- = (+-k + sqrt(k^2 + 4 w0^2))/2, where
    e^{-i w r} = -i (w+) or +i (w-): destabilising crossings at r = (pi/2 + 2 pi j)/w+,
    stabilising ones at r = (3 pi/2 + 2 pi j)/w- (Cooke & Grossman 1982; directions checked
    by the root count).  The second factor, s + a + b e^{-s h} with b > a > 0, is stable for
    h < arccos(-a/b)/sqrt(b^2 - a^2) and unstable beyond (one crossing frequency), here with
    h = r/2.  The windows are where both factors are stable, within [0, r_max].
    """
    wp = (k + math.sqrt(k * k + 4 * w0 * w0)) / 2
    wm = (-k + math.sqrt(k * k + 4 * w0 * w0)) / 2
    events = []  # (r, +2 unstable roots or -2)
    j = 0
    while (math.pi / 2 + 2 * math.pi * j) / wp < r_max:
        events.append(((math.pi / 2 + 2 * math.pi * j) / wp, 2))
        j += 1
    j = 0
    while (3 * math.pi / 2 + 2 * math.pi * j) / wm < r_max:
        events.append(((3 * math.pi / 2 + 2 * math.pi * j) / wm, -2))
        j += 1
    r_second = 2 * math.acos(-a / b) / math.sqrt(b * b - a * a)
    windows, unstable, start = [], 0, 0.0
    for r, dn in sorted(events):
        if r >= r_second:
            break
        if unstable == 0 and dn > 0:
            windows.append((start, r))
        unstable += dn
        if unstable == 0:
            start = r
    if unstable == 0 and start < r_second:
        windows.append((start, min(r_second, r_max)))
    return windows


TWO_DELAYS = {
    "file": "two_delays",
    # exact_windows_two_delays(): [0, 0.64387248) and (2.87409523, 3.13161984); beyond, two
    # or more roots in Re s > 0 up to r = 5 (root count on a grid of step 0.001)
    "windows": [(0.0, 0.64387247954121502), (2.8740952347005830, 3.1316198368496093)],
    "sweep": (0.01, 5.0),
    "r": 0.5,
    # the true L2 gain w -> z at r = 0.5 (open loop, z = [x1; x3; 0.1 u]):
    # |G(iw)| = sqrt(1 + 1/|f2(iw)|^2) / |f1(iw)| with the two factors f1, f2 above; sup over
    # w by a scan of [0, 50] (20001 points) and golden-section refinement (mpmath)
    "l2_gain": 1.5572282304881477,
    "l2_peak_frequency": 2.4379970854896503,
}


def exact_margin_delayed_input(k1: float = 1.0, k2: float = 1.5) -> float:
    """Exact delay margin of x1' = x2, x2' = u(t - r), u = -k1 x1 - k2 x2 (independent).

    Delta(s) = s^2 + (k2 s + k1) e^{-s r}, stable at r = 0 for k1, k2 > 0.  On the axis,
    w^2 = |k1 + i k2 w|, i.e. w^4 = k1^2 + k2^2 w^2, w^2 = (k2^2 + sqrt(k2^4 + 4 k1^2))/2,
    the only crossing frequency (so every crossing destabilises), and e^{-i w r} =
    w^2/(k1 + i k2 w) gives w r = atan2(k2 w, k1) (mod 2 pi): the first crossing is at
    r* = atan2(k2 w, k1)/w.
    """
    w = math.sqrt((k2 * k2 + math.sqrt(k2 ** 4 + 4 * k1 * k1)) / 2)
    return math.atan2(k2 * w, k1) / w


DELAYED_INPUT = {
    "file": "delayed_input_plant",
    # the fixed gain of the shipped example (u = K x, applied at t - r)
    "K": [[-1.0, -1.5]],
    "margin": 0.72807534609808457,   # exact_margin_delayed_input(1, 1.5)
    "crossing_frequency": 1.6217889265712221,
    "r": 0.5,
    # the true L2 gain w -> z = [x1; 0.1 u] of that loop at r = 0.5:
    # sqrt(1 + 0.01 |1 + 1.5 i w|^2) / |Delta(i w)|, sup by scan of [0, 50] + golden section
    "l2_gain": 1.0712414636570620,
    "l2_peak_frequency": 1.5712677709818127,
    # synthesis at r = 2 (the case): a gain known to stabilise it, margin
    # exact_margin_delayed_input(0.1, 0.5) = 2.27070584 > 2
    "synthesis_delay": 2.0,
    "K_stabilising_at_2": [[-0.1, -0.5]],
    "margin_K_stabilising_at_2": 2.2707058426828202,
}


TWO_SEGMENTS = {
    "file": "two_segments",
    # x' = 0.395 x - int_{-r}^{-r/2} x(t+tau) dtau - 5 int_{-r/2}^0 cos(12 tau) x(t+tau) dtau:
    # Delta(0) = -0.395 + r/2 + (5/12) sin(6 r) vanishes at the three real crossings
    # (mpmath.findroot); the complex pair crosses at w = 0.58133180581318517 (findroot on
    # Delta(i w; r) = 0); root counts 1, 0, 1, 0, 2 on the pieces of (0, 3] (argument
    # principle on a grid of step 0.001, numpy, and mpmath at chosen points up to r = 8)
    "windows": [(0.14691791504952209, 0.45455058832413679),
                (1.0039275860179657, 1.9743075957535908)],
    "real_crossings": [0.14691791504952209, 0.45455058832413679, 1.0039275860179657],
    "complex_crossing": {"r": 1.9743075957535908, "w": 0.58133180581318517},
    "sweep": (0.01, 3.0),
    "r": 0.3,
    # the true L2 gain w -> z = [x; 0.1 u] at r = 0.3 (open loop): sup 1/|Delta(i w)|, at
    # w = 0 (scan of [0, 100]): 1/(-0.395 + 0.15 + (5/12) sin 1.8)
    "l2_gain": 6.2200718831357415,
    "l2_peak_frequency": 0.0,
}
