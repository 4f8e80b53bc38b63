"""Further delays and kernel segments of the model (issue 17): kr.Lag (the affine parser),
kr.DelayTerm and kr.KernelSegment validation, merging, the closed loop with input delays,
and the terms at one r (discrete_terms / distributed_terms and their errors)."""

import math

import numpy as np
import pytest

import krasovskii as kr
from krasovskii import DelaySystem, DelayTerm, KernelSegment, Lag, ValidationError


# ------------------------------------------------------------------ the parser
@pytest.mark.parametrize("text, scale, offset", [
    ("r", 1.0, 0.0),
    ("r/2", 0.5, 0.0),
    ("0.5*r", 0.5, 0.0),
    ("r + 0.2", 1.0, 0.2),
    ("2*r", 2.0, 0.0),
    ("r*3", 3.0, 0.0),
    ("-r", -1.0, 0.0),
    ("-r/2", -0.5, 0.0),
    ("(r + 1)/4", 0.25, 0.25),
    ("2*(r - 0.1)", 2.0, -0.2),
    ("1e-1*r", 0.1, 0.0),
    ("+r - -1", 1.0, 1.0),
    (" 3 ", 0.0, 3.0),
    ("1/2", 0.0, 0.5),
    ("r - r + 1", 0.0, 1.0),
    (0.25, 0.0, 0.25),
    (2, 0.0, 2.0),
])
def test_accepted_lags(text, scale, offset):
    lag = Lag.parse(text, "delay[0].at")
    assert lag.scale == pytest.approx(scale, abs=1e-15)
    assert lag.offset == pytest.approx(offset, abs=1e-15)
    assert lag.at(3.0) == pytest.approx(scale * 3.0 + offset, abs=1e-15)
    assert lag.fixed == (scale == 0.0)
    # what is written reads back to the same function
    assert Lag.parse(str(lag)).same_as(lag)


@pytest.mark.parametrize("value, why", [
    ("r*r", "not affine in r"),
    ("r*(r + 1)", "not affine in r"),
    ("1/r", "divides by r"),
    ("2/(r + 1)", "divides by r"),
    ("r/0", "divides by zero"),
    ("x", "names 'x'"),
    ("tau", "names 'tau'"),
    ("r**2", "operator other than"),
    ("r % 2", "operator other than"),
    ("sin(r)", "something other than numbers and r"),
    ("[r]", "something other than numbers and r"),
    ("'r'", "something other than numbers and r"),
    ("True", "something other than numbers and r"),
    ("r +", "is not an expression"),
    ("", "expected an affine expression"),
    ("r" + " + r" * 100, "expected an affine expression"),
    (True, "expected a number or an affine expression"),
    (None, "expected a number or an affine expression"),
    ([1, 2], "expected a number or an affine expression"),
    (math.inf, "expected a finite number"),
    (math.nan, "expected a finite number"),
    ("1e400*r", "not finite"),
    ("__import__('os')", "something other than numbers and r"),
])
def test_refused_lags_name_the_field(value, why):
    with pytest.raises(ValidationError) as info:
        Lag.parse(value, "delay[1].at")
    msg = str(info.value)
    assert msg.startswith("delay[1].at: "), msg
    assert why in msg, msg
    assert "\n" not in msg


def test_a_lag_is_kept_as_written_and_evaluated_exactly():
    lag = Lag.parse("r/3 + 0.1")
    assert str(lag) == "r/3 + 0.1"
    assert lag.at(0.3) == pytest.approx(0.2, abs=1e-16)
    assert Lag.parse(lag) is lag


# ------------------------------------------------------------------ data objects
def test_delay_term_parses_its_delay_and_the_system_checks_shapes():
    d = DelayTerm("r/2", A=[[1.0, 0.0], [0.0, 1.0]])
    assert isinstance(d.at, Lag) and d.at.scale == 0.5
    with pytest.raises(ValidationError, match=r"^delay\.at: "):
        DelayTerm("r*r")
    with pytest.raises(ValidationError, match=r"delay\[1\]\.A"):
        DelaySystem(A1=np.eye(2), delays=[DelayTerm(1.0, A=np.eye(2)),
                                          DelayTerm(2.0, A=np.eye(3))])
    with pytest.raises(ValidationError, match=r"delay\[0\]\.B1"):
        DelaySystem(A1=np.eye(2), B1=[[1.0], [0.0]], delays=[DelayTerm("r", B1=[[1.0]])])
    with pytest.raises(ValidationError, match=r"delay\[0\]\.C"):
        DelaySystem(A1=np.eye(2), C1=[[1.0, 0.0]], delays=[DelayTerm("r", C=[[1.0]])])
    with pytest.raises(ValidationError, match=r"^delay\[0\]\.at: .*not a delay > 0"):
        DelaySystem(A1=np.eye(1), delays=[DelayTerm(-1.0, A=[[1.0]])])
    with pytest.raises(ValidationError, match=r"^delay\[0\]\.at: "):
        DelaySystem(A1=np.eye(1), delays=[DelayTerm(0, A=[[1.0]])])
    with pytest.raises(ValidationError, match=r"^delay\[0\]: expected a DelayTerm"):
        DelaySystem(A1=np.eye(1), delays=[3.0])
    with pytest.raises(ValidationError, match=r"^delays: "):
        DelaySystem(A1=np.eye(1), delays="r")
    # absent matrices are zeros of the right shapes
    s = DelaySystem(A1=np.eye(2), B1=[[1.0], [0.0]], C1=[[1.0, 0.0]],
                    delays=[DelayTerm("r", A=np.eye(2))])
    d = s.delays[0]
    assert d.C.shape == (1, 2) and d.B1.shape == (2, 1) and d.B2.shape == (2, 0)
    assert d.D1.shape == (1, 1) and not np.any(d.C)
    assert not d.A.flags.writeable


def test_kernel_segment_validation():
    b = kr.KernelBasis.from_expressions(["1"])
    seg = KernelSegment(("-r", "-r/2"), b, A3=[[1.0]])
    assert seg.window[0].scale == -1.0 and seg.window[1].scale == -0.5
    for bad in ("-r", ("-r",), ("-r", "0", "1"), 5):
        with pytest.raises(ValidationError, match=r"^kernel\.window: expected two edges"):
            KernelSegment(bad, b)
    with pytest.raises(ValidationError, match=r"^kernel\.window\[0\]: "):
        KernelSegment(("r*r", "0"), b)
    with pytest.raises(ValidationError, match=r"^kernel\[0\]\.window: .*expected a < b <= 0"):
        DelaySystem(A1=[[-1.0]], segments=[KernelSegment((-1.0, -2.0), b, A3=[[1.0]])])
    with pytest.raises(ValidationError, match=r"^kernel\[0\]\.window: .*expected a < b <= 0"):
        DelaySystem(A1=[[-1.0]], segments=[KernelSegment((-1.0, 0.5), b, A3=[[1.0]])])
    with pytest.raises(ValidationError, match=r"^kernel\[0\]\.window: .*beyond 0"):
        DelaySystem(A1=[[-1.0]], segments=[KernelSegment((-1.0, "r"), b, A3=[[1.0]])])
    with pytest.raises(ValidationError, match=r"^kernel\[1\]\.A3: "):
        DelaySystem(A1=[[-1.0]], segments=[KernelSegment(("-r", "-r/2"), b, A3=[[1.0]]),
                                           KernelSegment(("-r/2", 0), b, A3=[[1.0, 2.0]])])
    with pytest.raises(ValidationError, match=r"^kernel\[0\]\.basis: "):
        DelaySystem(A1=[[-1.0]], segments=[KernelSegment(("-r", 0), "1", A3=[[1.0]])])
    with pytest.raises(ValidationError, match=r"^kernel\[0\]: expected a KernelSegment"):
        DelaySystem(A1=[[-1.0]], segments=[("-r", 0)])


# ------------------------------------------------------------------ merge
def test_delays_at_the_same_lag_are_merged():
    s = DelaySystem(A1=np.eye(2), B1=[[0.0], [1.0]],
                    delays=[DelayTerm("r/2", A=[[1.0, 2.0], [3.0, 4.0]]),
                            DelayTerm(0.7, A=np.eye(2)),
                            DelayTerm("0.5*r", A=[[0.5, 0.0], [0.0, 0.5]], B1=[[1.0], [0.0]])])
    assert len(s.delays) == 2
    merged = s.delays[0]
    assert merged.at.same_as(Lag(0.5, 0.0))
    assert np.array_equal(merged.A, [[1.5, 2.0], [3.0, 4.5]])
    assert np.array_equal(merged.B1, [[1.0], [0.0]])
    assert s.delays[1].at.fixed and s.delays[1].at.offset == 0.7
    # "r" and a fixed 1.0 agree at r = 1 only: not merged
    s2 = DelaySystem(A1=[[-1.0]], delays=[DelayTerm("r", A=[[1.0]]), DelayTerm(1.0, A=[[1.0]])])
    assert len(s2.delays) == 2


# ------------------------------------------------------------------ closed loop
def test_closed_loop_puts_the_input_delay_at_the_state_delay():
    # double integrator with u(t - r), z = [x1; 0.1 u]: u = K x
    s = DelaySystem(A1=[[0.0, 1.0], [0.0, 0.0]], B1=[[0.0], [0.0]], B2=[[0.0], [1.0]],
                    C1=[[1.0, 0.0], [0.0, 0.0]], D1=[[0.0], [0.1]],
                    delays=[DelayTerm("r", B1=[[0.0], [1.0]], D1=[[0.0], [0.2]],
                                      C=[[0.0, 0.3], [0.0, 0.0]])])
    K = np.array([[-1.0, -1.5]])
    cl = s.closed_loop(K)
    assert cl.p == 0 and cl.q == 1
    assert np.array_equal(cl.A1, [[0.0, 1.0], [0.0, 0.0]])        # B1 = 0: no instant part
    assert np.allclose(cl.C1, [[1.0, 0.0], [-0.1, -0.15]], rtol=0, atol=1e-16)  # C1 + D1 K
    d = cl.delays[0]
    assert np.array_equal(d.A, [[0.0, 0.0], [-1.0, -1.5]])         # A_k + B1_k K
    assert np.allclose(d.C, [[0.0, 0.3], [-0.2, -0.3]])            # C_k + D1_k K
    assert d.B1.shape == (2, 0)
    # the characteristic function of the loop is s^2 + (1.5 s + 1) e^{-s r}
    r, z = 0.4, 0.3 + 1.1j
    terms = cl.discrete_terms(r)
    M = z * np.eye(2) - cl.A1 - sum(t.A * np.exp(-z * t.h) for t in terms)
    assert np.linalg.det(M) == pytest.approx(z ** 2 + (1.5 * z + 1) * np.exp(-z * r), rel=1e-14)
    with pytest.raises(ValidationError, match=r"^K: "):
        s.closed_loop([[1.0, 2.0, 3.0]])


# ------------------------------------------------------------------ terms at one r
def test_discrete_terms_and_history_length():
    s = DelaySystem(A1=[[-1.0]], A2=[[0.5]], C1=[[1.0]],
                    delays=[DelayTerm("r/2", A=[[0.1]]), DelayTerm(2.5, C=[[0.2]])])
    terms = s.discrete_terms(1.0)
    assert [t.source for t in terms] == ["A2/C2", "delay[0]", "delay[1]"]
    assert [t.h for t in terms] == [1.0, 0.5, 2.5]
    assert s.history_length(1.0) == 2.5
    assert s.history_length(4.0) == 4.0
    # without A2, C2 the paper's x(t - r) is no term
    s0 = DelaySystem(A1=[[-1.0]], delays=[DelayTerm(1.0, A=[[0.3]])])
    assert [t.source for t in s0.discrete_terms(2.0)] == ["delay[0]"]
    assert s0.single_delay is False and DelaySystem(A1=[[-1.0]]).single_delay is True
    with pytest.raises(kr.UnsupportedModelError, match=r"^the thing: "):
        s0.require_single_delay("the thing")


def test_discrete_terms_refuse_a_delay_not_positive_at_r():
    s = DelaySystem(A1=[[-1.0]], delays=[DelayTerm("1 - r", A=[[0.3]])])
    assert s.discrete_terms(0.5)[0].h == 0.5
    for r in (1.0, 2.0):
        with pytest.raises(ValidationError) as info:
            s.discrete_terms(r)
        assert str(info.value).startswith("delay[0].at: 1 - r = ")
        assert "expected a delay > 0" in str(info.value)


def test_distributed_terms_and_their_errors():
    b1 = kr.KernelBasis.from_expressions(["1"])
    b2 = kr.KernelBasis.from_expressions(["sin(12*tau)", "cos(12*tau)"])
    s = DelaySystem(A1=[[0.395]], segments=[KernelSegment(("-r", "-r/2"), b1, A3=[[-1.0]]),
                                            KernelSegment(("-r/2", 0), b2, A3=[[0.0, -5.0]])])
    t0, t1 = s.distributed_terms(0.3)
    assert (t0.a, t0.b, t0.source) == (-0.3, -0.15, "kernel[0]")
    assert (t1.a, t1.b, t1.source) == (-0.15, 0.0, "kernel[1]")
    assert t1.length == pytest.approx(0.15)
    assert np.allclose(t1.m_at(-0.1), [math.sin(-1.2), math.cos(-1.2)])
    # overlapping at some r only
    s_ov = DelaySystem(A1=[[-1.0]], segments=[KernelSegment(("-r", "-r/2"), b1, A3=[[1.0]]),
                                              KernelSegment((-0.3, 0), b1, A3=[[1.0]])])
    assert len(s_ov.distributed_terms(1.0)) == 2
    with pytest.raises(ValidationError, match=r"^kernel\[1\]\.window: .*overlap at r = 0\.4"):
        s_ov.distributed_terms(0.4)
    # the paper's term on [-r, 0] overlaps a segment inside it
    s_p = DelaySystem(A1=[[-1.0]], A3=[[1.0]], basis=b1,
                      segments=[KernelSegment(("-2*r", "-r/2"), b1, A3=[[1.0]])])
    with pytest.raises(ValidationError, match=r"^kernel\[0\]\.window: .*A3/C3.*overlap"):
        s_p.distributed_terms(1.0)
    # empty at some r, beyond 0 at some r
    s_e = DelaySystem(A1=[[-1.0]], segments=[KernelSegment(("-r", -0.5), b1, A3=[[1.0]])])
    assert len(s_e.distributed_terms(1.0)) == 1
    with pytest.raises(ValidationError, match=r"^kernel\[0\]\.window: .*is empty"):
        s_e.distributed_terms(0.25)
    s_b = DelaySystem(A1=[[-1.0]], segments=[KernelSegment((-2.0, "r - 1"), b1, A3=[[1.0]])])
    assert len(s_b.distributed_terms(0.5)) == 1
    with pytest.raises(ValidationError, match=r"^kernel\[0\]\.window: .*beyond 0"):
        s_b.distributed_terms(1.5)
