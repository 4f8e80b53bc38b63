"""The closed-form bound of the kernel growth (issue 20): it settles the limit
``kernel_growth`` without the 33 sampled matrix exponentials only where the sampled check
would pass.  References: ||m(tau)|| on a fine grid by scipy's expm (an independent
evaluation), and the sampled check itself."""

import math

import numpy as np
import pytest
import scipy.linalg as sla

from krasovskii import KernelBasis
from krasovskii._limits import KernelLimitError
from krasovskii._model.windows import growth_modes, growth_upper, window_growth


def _fine_growth(M, m0, L, b=0.0, points=2001):
    """log10 max ||m(b + sigma)|| / ||m(b)|| over sigma in [-L, 0] on a fine grid."""
    mb = sla.expm(M * b) @ m0
    sig = np.linspace(-L, 0.0, points)
    vals = np.array([np.linalg.norm(sla.expm(M * s) @ mb) for s in sig])
    return math.log10(vals.max() / np.linalg.norm(mb))


@pytest.mark.parametrize("exprs", [["1", "sin(12*tau)", "cos(12*tau)"], ["exp(-10*tau)"],
                                   ["1", "exp(-10*tau)"], ["exp(tau)*sin(3*tau)",
                                                          "exp(tau)*cos(3*tau)"],
                                   ["exp(-2*tau)*sin(30*tau)", "exp(-2*tau)*cos(30*tau)", "1"]])
def test_bound_covers_the_growth_and_grows_with_the_window(exprs):
    b = KernelBasis.from_expressions(exprs)
    modes = growth_modes(b.M, b.m0)
    n0 = float(np.linalg.norm(b.m0))
    last = -math.inf
    for L in (0.01, 0.1, 0.5, 1.0, 2.6, 5.0):
        u = growth_upper(modes, L, 0.0, n0)
        assert u >= last  # non-decreasing in the window length
        last = u
        assert u >= _fine_growth(b.M, b.m0, L) - 1e-12
        assert u >= window_growth(b.M, b.m0, L) - 1e-12
        # a window [b - L, b] away from 0 (a kernel segment), relative to m(b)
        bb = -0.37
        mb = sla.expm(b.M * bb) @ b.m0
        ub = growth_upper(modes, L, bb, float(np.linalg.norm(mb)))
        assert ub >= _fine_growth(b.M, b.m0, L, bb) - 1e-12


def test_random_bases_never_undercut_the_sampled_check():
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(400):
        rho = int(rng.integers(1, 5))
        M = rng.normal(size=(rho, rho)) * rng.choice([0.1, 1.0, 10.0])
        m0 = rng.normal(size=rho)
        modes = growth_modes(M, m0)
        for L in (0.05, 0.7, 2.0):
            u = growth_upper(modes, L, 0.0, float(np.linalg.norm(m0)))
            if math.isfinite(u):
                checked += 1
                assert u >= window_growth(M, m0, L) - 1e-9
    assert checked > 500


def test_no_bound_where_the_check_must_sample():
    # polynomials (a defective M) and a stable evaluator: sampled as before
    assert growth_modes(KernelBasis.monomials(3).M, KernelBasis.monomials(3).m0) is None
    assert not KernelBasis.legendre(4, 1.0).growth_settled(1.0)
    # exp(800 tau) alone at r = 1: the samples underflow, the sampled check refuses it;
    # the bound must not settle it either
    M, m0 = np.array([[800.0]]), np.array([1.0])
    assert window_growth(M, m0, 1.0) == math.inf
    assert growth_upper(growth_modes(M, m0), 1.0, 0.0, 1.0) == math.inf


def test_settled_where_the_sampled_check_passes_and_the_limit_still_bites():
    b = KernelBasis.from_expressions(["1", "sin(12*tau)", "cos(12*tau)"])
    for r in (0.01, 0.3, 2.6, 10.0):
        assert b.growth_settled(r)
    # exp(-10 tau): log10 growth ~ 10 r / ln 10; the limit 1e12 near r = 2.8
    e = KernelBasis.from_expressions(["exp(-10*tau)"])
    assert e.growth_settled(1.0)
    assert not e.growth_settled(2.8)
    with pytest.raises(KernelLimitError):
        e.gram(2.9)
