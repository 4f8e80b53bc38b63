"""Exact delays in and out (issue 17): DelaySystem.from_delay_lft (the LFT of MATLAB's
getDelayModel / ControlSystems.jl's DelayLtiSystem) and to_statespace(pade=(r, order)).

The transfer function of the LFT is evaluated here by its own formula,
H11 + H12 T (I - H22 T)^{-1} H21 with T = diag(e^{-s tau_i}) and H the delay-free plant,
and compared with the transfer function of the returned DelaySystem written out by hand
from its matrices; the Pade models are compared with python-control's own ``pade``.
"""

import control
import numpy as np
import pytest

import krasovskii as kr
from krasovskii import DelaySystem
from krasovskii._errors import DimensionError, ValidationError
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._model.statespace import pade_coefficients

RNG = np.random.default_rng(17)
N, NV, NY, ND = 3, 2, 2, 2
BLOCKS = {
    "A": RNG.normal(size=(N, N)) - 2 * np.eye(N),
    "B1": RNG.normal(size=(N, NV)),
    "B2": RNG.normal(size=(N, ND)),
    "C1": RNG.normal(size=(NY, N)),
    "C2": RNG.normal(size=(ND, N)),
    "D11": RNG.normal(size=(NY, NV)),
    "D12": RNG.normal(size=(NY, ND)),
    # the second input (the disturbance w) must not reach y through a delayed channel
    "D21": np.column_stack([RNG.normal(size=ND), np.zeros(ND)]),
    "D22": np.zeros((ND, ND)),
}
S_POINTS = (0.3 + 0.8j, -0.2 + 2.5j, 1.0 - 0.1j, 0.01 + 9.0j)


def _lft_transfer(b, taus, s):
    """y/v of the LFT with d_i(t) = e_i(t - tau_i), by the LFT formula."""
    R = np.linalg.inv(s * np.eye(b["A"].shape[0]) - b["A"])
    H11 = b["C1"] @ R @ b["B1"] + b["D11"]
    H12 = b["C1"] @ R @ b["B2"] + b["D12"]
    H21 = b["C2"] @ R @ b["B1"] + b["D21"]
    H22 = b["C2"] @ R @ b["B2"] + b["D22"]
    T = np.diag(np.exp(-s * np.asarray(taus, dtype=float)))
    return H11 + H12 @ T @ np.linalg.solve(np.eye(len(taus)) - H22 @ T, H21)


def _system_transfer(system, r, s):
    """[u w] -> z of a DelaySystem with discrete delays, written out from its matrices."""
    n = system.n
    Ms = s * np.eye(n) - system.A1
    B = np.hstack([system.B1, system.B2]).astype(complex)
    C = system.C1.astype(complex)
    D = np.hstack([system.D1, system.D2]).astype(complex)
    for t in system.discrete_terms(r):
        e = np.exp(-s * t.h)
        Ms = Ms - t.A * e
        B = B + np.hstack([t.B1, t.B2]) * e
        C = C + t.C * e
        D = D + np.hstack([t.D1, np.zeros_like(system.D2)]) * e
    return C @ np.linalg.solve(Ms, B) + D


def test_the_blocks_give_the_retarded_system_of_the_lft():
    taus = [0.3, 0.7]
    sys = DelaySystem.from_delay_lft(BLOCKS, taus, inputs=1)
    assert (sys.n, sys.p, sys.q, sys.m) == (N, 1, 1, NY)
    assert len(sys.delays) == 2 and all(d.at.fixed for d in sys.delays)
    d0 = sys.delays[0]
    b2, c2, d21 = BLOCKS["B2"][:, :1], BLOCKS["C2"][:1], BLOCKS["D21"][:1]
    assert np.allclose(d0.A, b2 @ c2) and np.allclose(d0.B1, b2 @ d21[:, :1])
    assert np.allclose(d0.C, BLOCKS["D12"][:, :1] @ c2)
    assert np.allclose(d0.D1, BLOCKS["D12"][:, :1] @ d21[:, :1])
    for s in S_POINTS:
        assert np.allclose(_system_transfer(sys, 1.0, s), _lft_transfer(BLOCKS, taus, s),
                           rtol=1e-11, atol=1e-12)


def test_a_statespace_with_its_partition_and_delays_in_r():
    b = BLOCKS
    ss = control.ss(b["A"], np.hstack([b["B1"], b["B2"]]), np.vstack([b["C1"], b["C2"]]),
                    np.block([[b["D11"], b["D12"]], [b["D21"], b["D22"]]]))
    taus = ["r", "r/2 + 0.1"]
    sys = DelaySystem.from_delay_lft(ss, taus, inputs=1)
    assert [str(d.at) for d in sys.delays] == taus
    for r in (0.4, 1.3):
        for s in S_POINTS:
            assert np.allclose(_system_transfer(sys, r, s),
                               _lft_transfer(b, [r, r / 2 + 0.1], s), rtol=1e-11, atol=1e-12)
    # nine blocks in order, D22 left out: the same system
    seq = [b[k] for k in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")]
    sys2 = DelaySystem.from_delay_lft(seq, taus, inputs=1)
    assert np.array_equal(sys2.delays[1].A, sys.delays[1].A)


def test_channels_at_the_same_delay_merge_and_a_zero_delay_folds_in():
    sys = DelaySystem.from_delay_lft(BLOCKS, [0.5, 0.5], inputs=2)
    assert len(sys.delays) == 1
    for s in S_POINTS:
        assert np.allclose(_system_transfer(sys, 1.0, s), _lft_transfer(BLOCKS, [0.5, 0.5], s),
                           rtol=1e-11, atol=1e-12)
    sys0 = DelaySystem.from_delay_lft(BLOCKS, [0, 0.4], inputs=2)
    assert len(sys0.delays) == 1
    assert np.allclose(sys0.A1, BLOCKS["A"] + BLOCKS["B2"][:, :1] @ BLOCKS["C2"][:1])
    for s in S_POINTS:
        assert np.allclose(_system_transfer(sys0, 1.0, s), _lft_transfer(BLOCKS, [0, 0.4], s),
                           rtol=1e-11, atol=1e-12)


def test_refusals_name_the_field():
    bad = dict(BLOCKS, D22=np.eye(ND) * 0.1)
    with pytest.raises(ValidationError, match=r"^D22: must be zero.*neutral.*algebraic"):
        DelaySystem.from_delay_lft(bad, [0.3, 0.7], inputs=1)
    leak = dict(BLOCKS, D21=np.ones((ND, NV)))
    with pytest.raises(ValidationError, match=r"^D12, D21: channel 0 .*w\(t - tau\)"):
        DelaySystem.from_delay_lft(leak, [0.3, 0.7], inputs=1)
    with pytest.raises(ValidationError, match=r"^tau\[1\]: .*negative"):
        DelaySystem.from_delay_lft(BLOCKS, [0.3, -0.7], inputs=1)
    with pytest.raises(ValidationError, match=r"^tau\[0\]: 'r\*r' is not affine"):
        DelaySystem.from_delay_lft(BLOCKS, ["r*r", 0.7], inputs=1)
    with pytest.raises(ValidationError, match=r"^tau\[0\]: expected a finite number"):
        DelaySystem.from_delay_lft(BLOCKS, [float("inf"), 0.7], inputs=1)
    with pytest.raises(ValidationError, match=r"^tau\[0\]: -r is not a delay > 0"):
        DelaySystem.from_delay_lft(BLOCKS, ["-r", 0.7], inputs=1)
    with pytest.raises(ValidationError, match=r"^inputs: expected an integer in \[0, 2\]"):
        DelaySystem.from_delay_lft(BLOCKS, [0.3, 0.7], inputs=3)
    with pytest.raises(DimensionError, match=r"^B2: "):
        DelaySystem.from_delay_lft(BLOCKS, [0.3, 0.7, 0.9], inputs=1)
    with pytest.raises(ValidationError, match=r"^lft: unknown block 'B3'"):
        DelaySystem.from_delay_lft(dict(BLOCKS, B3=1), [0.3, 0.7], inputs=1)
    with pytest.raises(ValidationError, match=r"^A: required"):
        DelaySystem.from_delay_lft({"B1": [[1.0]]}, [0.3], inputs=1)
    with pytest.raises(ValidationError, match=r"^lft: expected the nine blocks"):
        DelaySystem.from_delay_lft([BLOCKS["A"]], [0.3], inputs=1)
    ss = control.ss(-np.eye(2), np.ones((2, 1)), np.ones((1, 2)), 0)
    with pytest.raises(DimensionError, match=r"^tau: 2 delayed channels"):
        DelaySystem.from_delay_lft(ss, [0.1, 0.2], inputs=0)
    with pytest.raises(ValidationError, match=r"^lft: expected a continuous-time"):
        DelaySystem.from_delay_lft(control.ss(-0.5, 1, 1, 0, dt=0.1), [0.1], inputs=0)


# ------------------------------------------------------------------ Pade
@pytest.mark.parametrize("T, order", [(0.5, 1), (1.0, 2), (2.0, 3), (0.3, 5), (1.7, 8)])
def test_pade_coefficients_are_control_pade(T, order):
    num, den = pade_coefficients(T, order)
    cnum, cden = control.pade(T, order)
    assert np.allclose(num, cnum, rtol=1e-13) and np.allclose(den, cden, rtol=1e-13)


def test_a_single_input_delay_against_control_pade():
    # x' = -x + 2 u(t - h) + w, z = x: G_u = 2 e^{-s h}/(s + 1), G_w = 1/(s + 1)
    plant = DelaySystem(A1=[[-1.0]], B1=[[0.0]], B2=[[1.0]], C1=[[1.0]],
                        delays=[kr.DelayTerm("r/2", B1=[[2.0]])])
    r, order = 1.0, 3
    ss = plant.to_statespace(pade=(r, order))
    assert ss.nstates == 1 + order and ss.ninputs == 2 and ss.noutputs == 1
    ref_u = control.tf(*control.pade(r / 2, order)) * control.tf([2.0], [1.0, 1.0])
    ref_w = control.tf([1.0], [1.0, 1.0])
    for w in (0.0, 0.1, 1.0, 4.0, 30.0):
        got = ss(1j * w)
        assert got[0, 0] == pytest.approx(ref_u(1j * w), rel=1e-12, abs=1e-14)
        assert got[0, 1] == pytest.approx(ref_w(1j * w), rel=1e-12, abs=1e-14)
    assert ss.state_labels[:2] == ["x[0]", "pade0[0]"]


def test_a_pade_model_of_two_delays_converges_to_the_exact_response():
    system = read_system_file(example_path("two_delays")).system
    r = 0.5
    exact = [_system_transfer(system, r, 1j * w) for w in (0.1, 1.0, 2.4)]
    errors = []
    for order in (2, 6):
        ss = system.to_statespace(pade=(r, order))
        # the paper's x2(t - r) and x3(t - r/2): one channel each
        assert ss.nstates == 3 + 2 * order
        errors.append(max(np.max(np.abs(ss(1j * w) - g))
                          for w, g in zip((0.1, 1.0, 2.4), exact)))
    assert errors[1] < 1e-9 < errors[0]


def test_pade_refusals():
    seg = read_system_file(example_path("two_segments")).system
    with pytest.raises(ValidationError, match=r"^pade: the system has a distributed term"):
        seg.to_statespace(pade=(0.3, 2))
    plant = read_system_file(example_path("delayed_input_plant")).system
    for bad, pattern in (((0.5,), r"^pade: expected \(r, order\)"),
                         ((0.0, 2), r"^pade: the delay r must be"),
                         ((0.5, 0), r"^pade: the order must be"),
                         ((0.5, 2.5), r"^pade: the order must be"),
                         ("r", r"^pade: expected \(r, order\)")):
        with pytest.raises(ValidationError, match=pattern):
            plant.to_statespace(pade=bad)
    # without pade: refused (it has delay terms) unless the delay-free part is asked for
    with pytest.raises(ValidationError, match=r"delay terms \(delay\[0\]\).*delay_free=True"):
        plant.to_statespace()
    with pytest.warns(kr.ApproximationWarning, match=r"delay\[0\]"):
        assert plant.to_statespace(delay_free=True).nstates == 2
