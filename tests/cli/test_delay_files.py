"""System files with several delays (issue 17): the ``[[delay]]`` and ``[[kernel]]`` tables,
their one-line errors (exit 2, the field named), the writer's round trip, and the shipped
examples against their independent reference numbers (krasovskii._paper)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from krasovskii import _paper as paper
from krasovskii._errors import SystemFileError, ValidationError
from krasovskii._interface.cli import main
from krasovskii._interface.files import (example_path, parse_system_text,
                                         read_system_file)
from krasovskii._interface.system_writer import system_toml, write_system_file

HEAD = "[system]\nA1 = [[-1.0]]\n"
NEW_EXAMPLES = ("pietools_c", "two_delays", "delayed_input_plant", "two_segments")


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def load(name):
    return read_system_file(example_path(name))


# ------------------------------------------------------------------ reading
def test_delay_tables_are_read_with_their_lags_and_matrices():
    sf = parse_system_text(HEAD + """B1 = [[1.0]]
C1 = [[1.0]]
[[delay]]
at = "r/2"
A = [[0.5]]
C = [[0.25]]
[[delay]]
at = 1.5
B1 = [[2.0]]
D1 = [[0.1]]
[[delay]]
at = "0.5*r"
A = [[0.25]]
""")
    s = sf.system
    assert len(s.delays) == 2  # "r/2" and "0.5*r" merged
    d0, d1 = s.delays
    assert d0.at.scale == 0.5 and d0.at.offset == 0.0
    assert np.array_equal(d0.A, [[0.75]]) and np.array_equal(d0.C, [[0.25]])
    assert d1.at.fixed and d1.at.offset == 1.5
    assert np.array_equal(d1.B1, [[2.0]]) and np.array_equal(d1.D1, [[0.1]])
    assert not np.any(d1.A) and d1.B2.shape == (1, 0)
    assert [t.h for t in s.discrete_terms(4.0)] == [2.0, 1.5]


def test_kernel_tables_map_onto_the_model():
    one = parse_system_text(HEAD + '[[kernel]]\nbasis = ["1"]\nA3 = [[-0.5]]\n').system
    same = parse_system_text(HEAD + '[[kernel]]\nwindow = ["-r", 0]\nbasis = ["1"]\n'
                                    'A3 = [[-0.5]]\n').system
    today = parse_system_text(HEAD + '[kernel]\nbasis = ["1"]\nA3 = [[-0.5]]\n').system
    for s in (one, same, today):  # one [[kernel]] on [-r, 0] is the paper's term
        assert s.single_delay and np.array_equal(s.A3, [[-0.5]]) and not s.segments
    two = parse_system_text(HEAD + """[[kernel]]
window = ["-2*r", "-r"]
basis = ["1", "tau"]
A3 = [[1.0, 2.0]]
[[kernel]]
A3_tau = [["-5*cos(12*tau)"]]
""").system
    assert not two.single_delay and not np.any(two.A3)
    s0, s1 = two.segments
    assert s0.window[0].scale == -2.0 and s0.window[1].scale == -1.0
    assert s1.window[0].scale == -1.0 and s1.window[1].fixed  # no window: [-r, 0]
    taus = np.linspace(-0.9, -0.1, 5)
    k1 = np.array([s1.A3 @ s1.basis(t) for t in taus]).ravel()
    assert np.allclose(k1, -5 * np.cos(12 * taus), atol=1e-12)
    t0, t1 = two.distributed_terms(0.5)
    assert (t0.a, t0.b, t1.a, t1.b) == (-1.0, -0.5, -0.5, 0.0)


def test_the_output_dimension_may_come_from_a_delay_or_a_segment():
    s = parse_system_text(HEAD + "B2 = [[1.0]]\n[[delay]]\nat = 1\nC = [[2.0], [3.0]]\n").system
    assert s.m == 2 and not np.any(s.C1) and np.array_equal(s.delays[0].C, [[2.0], [3.0]])
    s = parse_system_text(HEAD + '[[kernel]]\nwindow = ["-r", "-r/2"]\nbasis = ["1"]\n'
                                 'A3 = [[1.0]]\nC3 = [[4.0]]\n[[kernel]]\nwindow = ["-r/2", 0]'
                                 '\nbasis = ["1"]\nA3 = [[1.0]]\n').system
    assert s.m == 1 and np.array_equal(s.segments[0].C3, [[4.0]])
    assert np.array_equal(s.segments[1].C3, [[0.0]])


def test_a_single_delay_table_reads_like_one_delay_and_todays_files_stay_valid():
    s = parse_system_text(HEAD + "[delay]\nat = 0.5\nA = [[0.1]]\n").system
    assert len(s.delays) == 1 and s.delays[0].at.offset == 0.5
    for name in ("example_4_1", "example_4_1_expr", "example_4_2_1", "example_4_2_2",
                 "classic_gkc"):
        assert load(name).system.single_delay


ERRORS = [
    ("[[delay]]\nat = -1\nA = [[1.0]]\n", r"delay\[0\]\.at: .*not a delay > 0"),
    ("[[delay]]\nat = 0\nA = [[1.0]]\n", r"delay\[0\]\.at: .*not a delay > 0"),
    ('[[delay]]\nat = "-r"\nA = [[1.0]]\n', r"delay\[0\]\.at: -r is not a delay > 0 for any r"),
    ('[[delay]]\nat = "-r - 1"\n', r"delay\[0\]\.at: .*not a delay > 0"),
    ('[[delay]]\nat = 1\n[[delay]]\nat = "r*r"\n', r"delay\[1\]\.at: 'r\*r' is not affine in r"),
    ("[[delay]]\nat = inf\n", r"delay\[0\]\.at: expected a finite number"),
    ("[[delay]]\nat = nan\n", r"delay\[0\]\.at: expected a finite number"),
    ('[[delay]]\nat = "1/r"\n', r"delay\[0\]\.at: .*divides by r"),
    ('[[delay]]\nat = "sin(r)"\n', r"delay\[0\]\.at: .*other than numbers and r"),
    ('[[delay]]\nat = "r ** 2"\n', r"delay\[0\]\.at: .*operator other than"),
    ('[[delay]]\nat = "t/2"\n', r"delay\[0\]\.at: .*names 't'"),
    ("[[delay]]\nat = true\n", r"delay\[0\]\.at: expected a number or an affine"),
    ("[[delay]]\nat = [1]\n", r"delay\[0\]\.at: expected a number or an affine"),
    ("[[delay]]\nA = [[1.0]]\n", r"delay\[0\]: missing required field at"),
    ('[[delay]]\nat = "r"\nA3 = [[1.0]]\n', r"delay\[0\]: unknown field\(s\) \['A3'\]"),
    ('[[delay]]\nat = "r"\nA = [[1.0, 2.0]]\n', r"delay\[0\]\.A: "),
    ('[[delay]]\nat = "r"\nA = [["x"]]\n', r"delay\[0\]\.A: expected numeric entries"),
    ('[[kernel]]\nwindow = [-1, -0.2]\nbasis = ["1"]\nA3 = [[1.0]]\n'
     '[[kernel]]\nwindow = [-0.5, 0]\nbasis = ["1"]\nA3 = [[1.0]]\n',
     r"kernel\[1\]\.window: \[-0\.5, 0\] overlaps the window of kernel\[0\]"),
    ('[[kernel]]\nwindow = [-0.5, -0.5]\nbasis = ["1"]\nA3 = [[1.0]]\n'
     '[[kernel]]\nwindow = [-0.2, 0]\nbasis = ["1"]\nA3 = [[1.0]]\n',
     r"kernel\[0\]\.window: .* is empty"),
    ('[[kernel]]\nwindow = ["-r/2", "-r"]\nbasis = ["1"]\nA3 = [[1.0]]\n'
     '[[kernel]]\nwindow = [-0.2, 0]\nbasis = ["1"]\nA3 = [[1.0]]\n',
     r"kernel\[0\]\.window: .*empty for every r > 0"),
    ('[[kernel]]\nwindow = [-1, 0.5]\nbasis = ["1"]\nA3 = [[1.0]]\n',
     r"kernel\[0\]\.window: .*beyond 0"),
    ('[[kernel]]\nwindow = ["-r", "r"]\nbasis = ["1"]\nA3 = [[1.0]]\n',
     r"kernel\[0\]\.window: .*beyond 0"),
    ('[[kernel]]\nwindow = "-r"\nbasis = ["1"]\nA3 = [[1.0]]\n',
     r"kernel\[0\]\.window: expected two edges"),
    ('[[kernel]]\nwindow = ["-r"]\nbasis = ["1"]\nA3 = [[1.0]]\n',
     r"kernel\[0\]\.window: expected two edges"),
    ('[[kernel]]\nwindow = ["-r", "x"]\nbasis = ["1"]\nA3 = [[1.0]]\n',
     r"kernel\[0\]\.window: 'x' names 'x'"),
    ('[[kernel]]\nwindow = ["-r", "-r/2"]\nbasis = ["1"]\nA3 = [[1.0]]\n'
     '[[kernel]]\nwindow = ["-r/2", 0]\nbasis = ["1"]\nA3 = [[1.0, 2.0]]\n',
     r"kernel\[1\]\.A3: "),
    ('[[kernel]]\nwindow = ["-r", "-r/2"]\nbasis = ["1"]\nA3 = [[1.0]]\n'
     '[[kernel]]\nwindow = ["-r/2", 0]\nA3 = [[1.0]]\n',
     r"kernel\[1\]: A3/C3 given without a basis"),
    ('[[kernel]]\nwindow = ["-r", "-r/2"]\nbasis = ["1"]\nA3 = [[1.0]]\n'
     '[[kernel]]\nwindow = ["-r/2", 0]\nA3_tau = [["exp(tau^2)"]]\n',
     r"kernel\[1\]\.A3_tau\[0\]\[0\]: "),
    ('[[kernel]]\nwindow = ["-r", "-r/2"]\nbasis = ["1"]\nA3 = [[1.0]]\n'
     '[[kernel]]\nwindow = ["-r/2", 0]\nbasis = ["1"]\nA3 = [[1.0]]\nA3_tau = [["1"]]\n',
     r"kernel\[1\]: give either A3/C3"),
    ('[[kernel]]\nwindow = ["-r", "-r/2"]\nbasis = ["1"]\nA3 = [[1.0]]\n'
     '[[kernel]]\nwindow = ["-r/2", 0]\n', r"kernel\[1\]: expected A3/C3 with a basis"),
    ('[[kernel]]\nwindow = ["-r", "-r/2"]\nbasis = ["1"]\nA3 = [[1.0]]\ntypo = 1\n',
     r"kernel\[0\]: unknown field\(s\) \['typo'\]"),
    ('[[kernel]]\nbasis = ["1"]\nA3 = [[1.0, 2.0]]\n', r"kernel\[0\]\.A3: "),
    ('[[kernel]]\nbasis = ["exp(tau^2)"]\nA3 = [[1.0]]\n', r"kernel\[0\]\.basis"),
]


@pytest.mark.parametrize("tail, pattern", ERRORS)
def test_bad_tables_are_one_line_errors_naming_the_field(tail, pattern, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(HEAD + tail)
    with pytest.raises((ValidationError, SystemFileError)) as info:
        read_system_file(path)
    assert "\n" not in str(info.value)
    code, out, err = run(capsys, "stability", path, "--delay", "1")
    assert code == 2, (code, err)
    assert out == ""
    assert err.startswith("krasovskii: error: ") and err.count("\n") == 1, err
    assert f"{path}: " in err
    import re
    assert re.search(pattern, err), err


def test_a_delay_key_that_is_not_a_table_is_refused():
    with pytest.raises(SystemFileError, match=r"^\[\[delay\]\]: expected tables"):
        parse_system_text("delay = 5\n" + HEAD)
    with pytest.raises(SystemFileError, match=r"^delay\[1\]: expected a table"):
        parse_system_text("delay = [{at = 1}, 5]\n" + HEAD)
    with pytest.raises(SystemFileError, match=r"^\[kernel\]: expected a table"):
        parse_system_text("kernel = 5\n" + HEAD)
    with pytest.raises(SystemFileError, match=r"^kernel\[0\]: expected a table"):
        parse_system_text("kernel = [5]\n" + HEAD)


OVERLAP_AT_SOME_R = HEAD + """B2 = [[1.0]]
C1 = [[1.0]]
[[kernel]]
window = ["-r", "-r/2"]
basis = ["1"]
A3 = [[-0.1]]
[[kernel]]
window = [-0.3, 0]
basis = ["1"]
A3 = [[-0.2]]
"""


@pytest.mark.parametrize("command", ["l2gain", "stability"])
def test_windows_that_overlap_at_the_analysed_r_exit_2(command, tmp_path, capsys):
    path = tmp_path / "overlap.toml"
    path.write_text(OVERLAP_AT_SOME_R)
    read_system_file(path)  # valid as a file: the windows are disjoint for r >= 0.6
    code, out, err = run(capsys, command, path, "--delay", "0.4")
    assert code == 2, (code, err)
    assert err.count("\n") == 1
    assert "kernel[1].window: the windows of kernel[0] [-0.4, -0.2] and kernel[1] " \
           "[-0.3, 0] overlap at r = 0.4" in err, err


def test_a_delay_not_positive_at_the_analysed_r_exits_2(tmp_path, capsys):
    path = tmp_path / "late.toml"
    path.write_text(HEAD + 'B2 = [[1.0]]\nC1 = [[1.0]]\n[[delay]]\nat = "1 - r"\nA = [[0.5]]\n')
    code, out, err = run(capsys, "l2gain", path, "--delay", "2")
    assert code == 2, (code, err)
    assert "delay[0].at: 1 - r = -1 at r = 2; expected a delay > 0" in err, err


# ------------------------------------------------------------------ writing
def _same_model(a, b):
    for name in ("A1", "A2", "A3", "B1", "B2", "C1", "C2", "C3", "D1", "D2"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.allclose(a.basis.M, b.basis.M) and np.allclose(a.basis.m0, b.basis.m0)
    assert len(a.delays) == len(b.delays) and len(a.segments) == len(b.segments)
    for d, e in zip(a.delays, b.delays):
        assert d.at.same_as(e.at)
        for name in ("A", "C", "B1", "B2", "D1"):
            assert np.array_equal(getattr(d, name), getattr(e, name)), name
    for s, t in zip(a.segments, b.segments):
        assert s.window[0].same_as(t.window[0]) and s.window[1].same_as(t.window[1])
        assert np.array_equal(s.A3, t.A3) and np.array_equal(s.C3, t.C3)
        assert np.allclose(s.basis.M, t.basis.M) and np.allclose(s.basis.m0, t.basis.m0)


@pytest.mark.parametrize("name", NEW_EXAMPLES + ("example_4_1", "example_4_2_1_expr"))
def test_read_write_read_gives_the_same_model(name, tmp_path):
    first = load(name)
    path = write_system_file(tmp_path / f"{name}.toml", first.system, delay=first.delay)
    second = read_system_file(path)
    _same_model(first.system, second.system)
    assert second.delay == first.delay
    third = parse_system_text(system_toml(second.system))
    _same_model(second.system, third.system)


def test_the_writer_keeps_lags_exact_and_writes_the_papers_term_next_to_segments():
    import krasovskii as kr
    b = kr.KernelBasis.from_expressions(["1", "tau"])
    s = kr.DelaySystem(A1=[[-1.0]], A3=[[0.1, 0.2]], basis=b,
                       delays=[kr.DelayTerm(kr.Lag(1 / 3, 0.1), A=[[0.3]]),
                               kr.DelayTerm(0.25, B2=None, A=[[0.1]])],
                       segments=[kr.KernelSegment(("-2*r", "-r"), b, A3=[[1.0, 2.0]])])
    text = system_toml(s)
    assert text.count("[[kernel]]") == 2 and 'window = ["-r", "0"]' in text
    back = parse_system_text(text).system
    assert back.delays[0].at.same_as(kr.Lag(1 / 3, 0.1))
    assert back.delays[1].at.fixed and back.delays[1].at.offset == 0.25
    # the same model: the paper's term came back as the segment on [-r, 0]
    for r in (0.3, 1.7):
        ta, tb = s.distributed_terms(r), back.distributed_terms(r)
        assert sorted((t.a, t.b) for t in ta) == sorted((t.a, t.b) for t in tb)
        assert sum(np.sum(t.A3) for t in ta) == sum(np.sum(t.A3) for t in tb)


# ------------------------------------------------------------------ shipped examples
def test_examples_lists_the_new_files(capsys):
    code, out, err = run(capsys, "examples", "--json")
    assert code == 0, err
    names = [r["name"] for r in json.loads(out)["examples"]]
    for name in NEW_EXAMPLES:
        assert name in names


def _E(s, lo, hi):
    """int_lo^hi e^{s tau} dtau (closed form)."""
    s = np.asarray(s, dtype=complex)
    small = np.abs(s) < 1e-12
    safe = np.where(small, 1.0, s)
    return np.where(small, hi - lo, (np.exp(safe * hi) - np.exp(safe * lo)) / safe)


# The characteristic functions written by hand from the examples' comments (independent of
# the files and of the library): the files must encode exactly these systems.
def _delta_pietools(s, r, b=2.99):
    return s + 2 - b * np.exp(-s) + np.exp(-2 * s)


def _delta_two_delays(s, r):
    return (s ** 2 + 0.8 * s * np.exp(-s * r) + 4) * (s + 1 + 1.72 * np.exp(-s * r / 2))


def _delta_delayed_input(s, r, k1=1.0, k2=1.5):
    return s ** 2 + (k2 * s + k1) * np.exp(-s * r)


def _delta_two_segments(s, r):
    cos_part = (_E(s + 12j, -r / 2, 0) + _E(s - 12j, -r / 2, 0)) / 2
    return s - 0.395 + _E(s, -r, -r / 2) + 5 * cos_part


def _delta_of_file(system, s, r, nodes=60):
    """det(s I - A1 - sum A e^{-s h} - sum int A3(m(tau) x I) e^{s tau} dtau), the kernels
    integrated by Gauss-Legendre quadrature on each window."""
    n = system.n
    M = s * np.eye(n, dtype=complex) - system.A1
    for t in system.discrete_terms(r):
        M = M - t.A * np.exp(-s * t.h)
    x, w = np.polynomial.legendre.leggauss(nodes)
    for t in system.distributed_terms(r):
        taus = (t.b - t.a) / 2 * x + (t.b + t.a) / 2
        blocks = t.A3.reshape(n, t.basis.rho, n)
        for tau, wt in zip(taus, w):
            K = np.einsum("i,aib->ab", t.basis(tau), blocks)
            M = M - K * np.exp(s * tau) * wt * (t.b - t.a) / 2
    return np.linalg.det(M)


@pytest.mark.parametrize("name, delta, gain", [
    ("pietools_c", _delta_pietools, None),
    ("two_delays", _delta_two_delays, None),
    ("delayed_input_plant", _delta_delayed_input, [[-1.0, -1.5]]),
    ("two_segments", _delta_two_segments, None),
])
def test_each_example_encodes_its_characteristic_function(name, delta, gain):
    system = load(name).system
    if gain is not None:
        system = system.closed_loop(np.array(gain))
    for r in (0.3, 1.1, 2.6):
        for s in (0.2 + 0.5j, -0.3 + 2.0j, 1.5 - 0.7j, 0.05 + 11.0j):
            got = _delta_of_file(system, s, r)
            want = delta(s, r)
            assert abs(got - want) <= 1e-10 * max(1.0, abs(want)), (name, r, s, got, want)


def _roots_right_of(delta, r, radius, x0=1e-9, points=1500):
    """The number of roots of delta(., r) in [x0, radius] x [-radius, radius] (argument
    principle; the step is refined until no phase jump exceeds 1 rad)."""
    while True:
        t = np.linspace(0, 1, points, endpoint=False)
        c = [x0 - 1j * radius, radius - 1j * radius, radius + 1j * radius, x0 + 1j * radius]
        z = np.concatenate([c[i] + (c[(i + 1) % 4] - c[i]) * t for i in range(4)] + [[c[0]]])
        v = delta(z, r)
        d = np.angle(v[1:] / v[:-1])
        if np.max(np.abs(d)) < 1.0:
            return int(round(d.sum() / (2 * np.pi)))
        points *= 4


def test_pietools_reference_numbers():
    ref = paper.PIETOOLS_C
    assert load("pietools_c").system.delays[0].at.fixed
    # Delta(0) = 3 - b: the margin in b
    assert _delta_pietools(0.0, 1.0, b=ref["margin_b"]) == pytest.approx(0.0, abs=1e-15)
    for b, root in ref["rightmost_root"].items():
        assert abs(_delta_pietools(root, 1.0, b=b)) < 1e-15
    # roots with Re s >= 0 satisfy |s + 2| <= b + 1: none at 2.99, one (real) at 3.01
    assert _roots_right_of(lambda s, r: _delta_pietools(s, r, 2.99), 1.0, 7.0) == 0
    assert _roots_right_of(lambda s, r: _delta_pietools(s, r, 3.01), 1.0, 7.0) == 1


def test_two_delays_reference_windows():
    ref = paper.TWO_DELAYS
    assert np.allclose(paper.exact_windows_two_delays(), ref["windows"], rtol=0, atol=1e-15)
    # every window edge is a root of Delta on the axis
    wp, wm = (0.8 + math.sqrt(16.64)) / 2, (-0.8 + math.sqrt(16.64)) / 2
    (_, e1), (s2, e2) = ref["windows"]
    assert abs(_delta_two_delays(1j * wp, e1)) < 1e-12
    assert abs(_delta_two_delays(1j * wm, s2)) < 1e-12
    assert abs(_delta_two_delays(1j * math.sqrt(1.72 ** 2 - 1), e2)) < 1e-12
    # the root count (|s| <= 6 bounds every root with Re s >= 0) on each piece
    for r, count in ((0.3, 0), (0.7, 2), (2.8, 2), (3.0, 0), (3.18, 2), (3.3, 4), (4.5, 4)):
        assert _roots_right_of(_delta_two_delays, r, 6.0) == count, r


def test_delayed_input_reference_margin():
    ref = paper.DELAYED_INPUT
    rs, w = ref["margin"], ref["crossing_frequency"]
    assert paper.exact_margin_delayed_input(1.0, 1.5) == pytest.approx(rs, rel=1e-15)
    assert abs(_delta_delayed_input(1j * w, rs)) < 1e-13
    for r, count in ((0.1, 0), (0.5, 0), (0.72, 0), (0.74, 2), (1.5, 2)):
        assert _roots_right_of(_delta_delayed_input, r, 5.0) == count, r
    k = ref["K_stabilising_at_2"]
    r2 = paper.exact_margin_delayed_input(-k[0][0], -k[0][1])
    assert r2 == pytest.approx(ref["margin_K_stabilising_at_2"], rel=1e-15) and r2 > 2
    assert _roots_right_of(lambda s, r: _delta_delayed_input(s, r, 0.1, 0.5), 2.0, 3.0) == 0


def test_two_segments_reference_windows():
    ref = paper.TWO_SEGMENTS
    for r in ref["real_crossings"]:
        assert abs(-0.395 + r / 2 + 5 / 12 * math.sin(6 * r)) < 1e-15
        assert abs(_delta_two_segments(0.0, r)) < 1e-13
    c = ref["complex_crossing"]
    assert abs(_delta_two_segments(1j * c["w"], c["r"])) < 1e-12
    # |s| <= 0.395 + 3 r + 1 bounds every root with Re s >= 0
    for r, count in ((0.1, 1), (0.3, 0), (0.6, 1), (1.5, 0), (1.9, 0), (2.1, 2), (2.9, 2)):
        assert _roots_right_of(_delta_two_segments, r, 0.395 + 3 * r + 1) == count, r
    (a1, b1), (a2, b2) = ref["windows"]
    assert (a1, b1, a2) == tuple(ref["real_crossings"]) and b2 == c["r"]


def test_l2_gain_reference_numbers_are_the_peaks_of_the_closed_forms():
    # the transfer functions by hand; the reference is the sup over a fine grid
    def peak(g, wmax):
        w = np.linspace(0, wmax, 200001)
        return np.max(g(w))
    r = paper.TWO_DELAYS["r"]
    g_b = lambda w: np.sqrt(1 + 1 / np.abs(1j * w + 1 + 1.72 * np.exp(-0.5j * w * r)) ** 2) \
        / np.abs(-w ** 2 + 0.8j * w * np.exp(-1j * w * r) + 4)
    assert peak(g_b, 50) == pytest.approx(paper.TWO_DELAYS["l2_gain"], rel=1e-7)
    r = paper.DELAYED_INPUT["r"]
    g_c = lambda w: np.sqrt(1 + 0.01 * np.abs(1 + 1.5j * w) ** 2) \
        / np.abs(_delta_delayed_input(1j * w, r))
    assert peak(g_c, 50) == pytest.approx(paper.DELAYED_INPUT["l2_gain"], rel=1e-7)
    r = paper.TWO_SEGMENTS["r"]
    g_d = lambda w: 1 / np.abs(_delta_two_segments(1j * w, r))
    assert peak(g_d, 100) == pytest.approx(paper.TWO_SEGMENTS["l2_gain"], rel=1e-9)
