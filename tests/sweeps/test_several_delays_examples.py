"""The evidence of issue 17 for the shipped examples with several delays, through the CLI.

Every command runs as a user types it (``krasovskii.__main__``'s ``main`` on the argument
list; the console script calls the same function).  The references are independent of the
library: :mod:`krasovskii._paper` (closed forms and mpmath, see its comments) and, written
here,

* a fixed-step classical Runge-Kutta integration of order 4 of each example (every lag a
  multiple of the step, delayed values between grid points from the cubic Hermite
  interpolant of the stored values and slopes, the history exact), the kernels of
  ``two_segments`` by augmented states in absolute time (int_{t-r}^{t-r/2} x ds, and
  int_{t-r/2}^{t} cos(12 s) x(s) ds, int sin(12 s) x(s) ds: cos(12 (s - t)) = cos 12s cos 12t
  + sin 12s sin 12t), with their initial values in closed form;
* the closed loops' characteristic functions by numpy: roots in Re s > 0 counted by the
  argument principle (the phase of det Delta(i w) along the axis; on a half circle of
  radius R > 4 sup ||Delta(s) - s I|| it winds as s^n), and the L2 gain
  sup_w sigma_max(Cz Delta(i w)^{-1} B2) by a grid and a bounded refinement, the tail
  above the grid bounded by ||Cz|| ||B2|| / (w - c) (|Delta(i w) - i w I| <= c).

The typed numbers of ``docs/pages/examples/several-delays-examples.md`` (the LMI windows of
``two_delays`` per degree, their decision variables) are read from the page and each
recomputed to its printed digits: the LMIs certify the printed end and not the next number
of the last printed digit outwards.  The LMIs never certify a delay where the system is
unstable (checked just outside every true window, at every degree shown).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from krasovskii import _paper as paper
from krasovskii._interface.cli import main
from krasovskii._interface.files import example_path

PAGE = Path(__file__).resolve().parents[2] / "docs" / "pages" / "examples" / \
    "several-delays-examples.md"
TOL = 1e-5
ENDS = 3 * TOL  # a sweep's window end is a zone edge about TOL from the crossing


def cli(capsys, *args):
    """Run ``krasovskii ARGS --json``; the parsed output (exit code 0 asserted)."""
    code = main([str(a) for a in args] + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def inside(intervals, windows, slack=0.0):
    """Every interval lies inside one of the windows."""
    return all(any(a - slack <= lo and hi <= b + slack for a, b in windows)
               for lo, hi in intervals)


# ---------------------------------------------------------------------- spectral sweeps
SPECTRAL = [  # (file, extra args, sweep range, exact windows)
    ("two_delays", (), paper.TWO_DELAYS["sweep"], paper.TWO_DELAYS["windows"]),
    ("delayed_input_plant", ("--gain", json.dumps(paper.DELAYED_INPUT["K"])), (0.01, 2.0),
     [(0.0, paper.DELAYED_INPUT["margin"])]),
    ("two_segments", (), paper.TWO_SEGMENTS["sweep"], paper.TWO_SEGMENTS["windows"]),
]


@pytest.mark.parametrize("name, extra, span, exact", SPECTRAL, ids=[s[0] for s in SPECTRAL])
def test_spectral_sweep_gives_the_reference_windows(capsys, name, extra, span, exact):
    lo, hi = span
    d = cli(capsys, "sweep", name, *extra, "--judge", "spectral", "--from", lo, "--to", hi,
            "--tol", TOL)
    exact = [(max(a, lo), min(b, hi)) for a, b in exact]
    assert d["status"] == "stable" and d["unknown"] == 0 and d["evidence"] == "crossings"
    assert len(d["intervals"]) == len(exact)
    for (a, b), (ea, eb) in zip(d["intervals"], exact):
        assert abs(a - ea) <= ENDS and abs(b - eb) <= ENDS
    assert inside(d["intervals"], exact)  # never beyond a true window
    # every end of a true window inside the range is a crossing, found to 1e-9
    ends = sorted({e for w in exact for e in w if lo < e < hi})
    crossings = [c["delay"] for c in d["crossings"]]
    for e in ends:
        assert min(abs(c - e) for c in crossings) <= 1e-9


# ---------------------------------------------------------------------- LMI sweeps
# (file, extra, range, grid, degree) -> the LMI windows must lie inside the true ones, never
# be cut by the roots (a cut would be an LMI certificate at an unstable delay), and converge
LMI_SWEEPS = {
    "delayed_input_plant": (("--gain", json.dumps(paper.DELAYED_INPUT["K"])), (0.01, 0.8), 9,
                            [(0.0, paper.DELAYED_INPUT["margin"])]),
    "two_segments": ((), (0.1, 2.1), 21, paper.TWO_SEGMENTS["windows"]),
    "two_delays": ((), (0.3, 0.7), 5, paper.TWO_DELAYS["windows"]),
}


def lmi_sweep(capsys, name, degree):
    extra, (lo, hi), grid, exact = LMI_SWEEPS[name]
    d = cli(capsys, "sweep", name, *extra, "--judge", "lmi", "--degree", degree, "--from", lo,
            "--to", hi, "--grid", grid, "--tol", TOL, "--no-progress")
    assert d["degree"] == degree
    assert d["cut_at"] == [], "an LMI certificate where the roots say unstable"
    assert inside(d["sampled_intervals"], exact), (d["sampled_intervals"], exact)
    assert inside(d["intervals"], exact)
    return d


def _gaps(intervals, exact):
    """Per true window: the widths the LMIs miss at each end (inf: window not reached)."""
    out = []
    for a, b in exact:
        mine = [(lo, hi) for lo, hi in intervals if a <= lo and hi <= b]
        out.append((math.inf, math.inf) if not mine else
                   (min(lo for lo, _ in mine) - a, b - max(hi for _, hi in mine)))
    return out


def test_lmi_sweeps_of_the_delayed_input_loop_converge(capsys):
    margin = paper.DELAYED_INPUT["margin"]
    ends = [lmi_sweep(capsys, "delayed_input_plant", d)["intervals"][-1][1] for d in range(4)]
    assert all(e < margin for e in ends) and ends == sorted(ends)
    assert margin - ends[0] < 0.05 and margin - ends[1] < 1e-3 and margin - ends[3] < 5 * TOL


@pytest.mark.parametrize("degree", [0, 1, 2, 3])
def test_lmi_sweeps_of_the_two_segment_kernel(capsys, degree):
    d = lmi_sweep(capsys, "two_segments", degree)
    # the page's typed row: the same command, every printed digit
    ndv, shown = typed_rows("two_segments LMI windows")[degree]
    assert d["decision_variables"] == ndv
    assert [(f"{a:.6f}", f"{b:.6f}") for a, b in d["intervals"]] == shown
    exact = paper.TWO_SEGMENTS["windows"]
    gaps = _gaps(d["intervals"], exact)
    if degree == 0:  # the segment bases alone certify nothing here
        assert d["intervals"] == []
        return
    # the real crossings (three of the four ends) are reached from degree 1 on
    assert gaps[0][0] < 5e-5 and gaps[0][1] < 5e-5 and gaps[1][0] < 1e-4
    assert gaps[1][1] < {1: 0.025, 2: 3e-4, 3: 1e-4}[degree]  # the complex pair's end


@pytest.mark.parametrize("degree", [0, 1, 2])
def test_lmi_sweeps_of_two_delays_reach_the_first_window_end(capsys, degree):
    d = lmi_sweep(capsys, "two_delays", degree)
    end = paper.TWO_DELAYS["windows"][0][1]
    (iv,) = d["intervals"]
    assert end - iv[1] < {0: 0.16, 1: 2e-3, 2: 4e-5}[degree]


# ---------------------------------------------------------------------- typed numbers
def typed_rows(mark):
    """The rows of the page's table after ``<!-- typed: MARK -->``: degree -> (decision
    variables, the windows of the row as printed, a list of (lo, hi) strings)."""
    text = PAGE.read_text()
    block = text.split(f"<!-- typed: {mark} -->", 1)[1].strip().split("\n\n", 1)[0]
    rows = {}
    for line in block.splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        windows = re.findall(r"\(([\d.]+), ([\d.]+)\)", " ".join(cells[2:]))
        rows[int(cells[0])] = (int(cells[1]), windows)
    return rows


def _certified(capsys, r, degree):
    d = cli(capsys, "stability", "two_delays", "--delay", r, "--degree", degree)
    return d["certified"], d["decision_variables"]


def test_the_typed_two_delay_windows_hold_to_their_printed_digits(capsys):
    rows = typed_rows("two_delays LMI windows")
    assert sorted(rows) == [0, 1, 2, 3, 4]
    exact = paper.TWO_DELAYS["windows"]
    for degree, (ndv, windows) in rows.items():
        for lo_s, hi_s in windows:
            lo, hi = float(lo_s), float(hi_s)
            assert inside([(lo, hi)], exact)
            points = [(hi, True), (hi + 10.0 ** -len(hi_s.split(".")[1]), False)]
            if lo > 0:  # the first window starts at r = 0
                points += [(lo, True), (lo - 10.0 ** -len(lo_s.split(".")[1]), False)]
            for r, want in points:
                got, n = _certified(capsys, r, degree)
                assert got == want, (degree, r)
                assert n == ndv
    assert [len(rows[d][1]) for d in range(5)] == [1, 1, 1, 2, 2]
    # the text: degrees 3 and 4 certify r = 0.643871, within 1.5e-6 of the exact end
    assert "certify r = 0.643871, within 1.5·10⁻⁶ of the exact end" in PAGE.read_text()
    assert exact[0][1] - 0.643871 < 1.5e-6
    for degree in (3, 4):
        assert _certified(capsys, 0.643871, degree)[0]


def test_the_typed_single_delay_counterpart(capsys, tmp_path):
    """The degree-4 comparison's other system: the r/2 term moved onto r (one delay, one
    segment, the same n = 3): its decision variables as typed, certified at r = 0.5 as
    two_delays is."""
    row = next(ln for ln in PAGE.read_text().splitlines()
               if ln.startswith("| the r/2 term on r (one delay) |"))
    ndv = int(row.split("|")[4])
    text = example_path("two_delays").read_text()
    head, tail = text.split("[[delay]]", 1)
    assert "A2 = [[0, 0, 0], [0, -0.8, 0], [0, 0, 0]]" in head
    f = tmp_path / "one_delay.toml"
    f.write_text(head.replace("A2 = [[0, 0, 0], [0, -0.8, 0], [0, 0, 0]]",
                              "A2 = [[0, 0, 0], [0, -0.8, 0], [0, 0, -1.72]]")
                 + tail.split("\n\n", 1)[1])
    d = cli(capsys, "stability", f, "--delay", 0.5, "--degree", 4)
    assert d["certified"] and d["decision_variables"] == ndv == 183
    d2 = cli(capsys, "stability", "two_delays", "--delay", 0.5, "--degree", 4)
    assert d2["certified"] and d2["decision_variables"] == 585


# ---------------------------------------------------------------------- soundness
UNSTABLE_POINTS = {  # just beyond each end of every true window, and inside unstable pieces
    "two_delays": [0.6440, 1.5, 2.8735, 3.1320, 4.0],
    "two_segments": [0.1465, 0.4550, 0.7, 1.0035, 1.9750, 2.5],
}


@pytest.mark.parametrize("name, degrees", [("two_delays", range(5)), ("two_segments", range(4))])
def test_the_lmis_never_certify_an_unstable_delay(capsys, name, degrees):
    for r in UNSTABLE_POINTS[name]:
        # the roots say unstable there (validated), so no degree may certify it
        roots = cli(capsys, "roots", name, "--delay", r)
        assert roots["status"] == "unstable" and roots["abscissa"] > 0
        for degree in degrees:
            d = cli(capsys, "stability", name, "--delay", r, "--degree", degree)
            assert not d["certified"], (name, r, degree)


def test_the_lmis_never_certify_the_delayed_input_loop_beyond_its_margin(capsys):
    K = json.dumps(paper.DELAYED_INPUT["K"])
    for r in (paper.DELAYED_INPUT["margin"] + 2e-4, 1.0, 2.0):
        for degree in range(4):
            d = cli(capsys, "stability", "delayed_input_plant", "--gain", K, "--delay", r,
                    "--degree", degree)
            assert not d["certified"], (r, degree)


# ---------------------------------------------------------------------- L2 gains
L2 = [("two_delays", (), paper.TWO_DELAYS),
      ("delayed_input_plant", ("--gain", json.dumps(paper.DELAYED_INPUT["K"])),
       paper.DELAYED_INPUT),
      ("two_segments", (), paper.TWO_SEGMENTS)]


@pytest.mark.parametrize("name, extra, ref", L2, ids=[s[0] for s in L2])
def test_l2gain_equals_the_reference(capsys, name, extra, ref):
    d = cli(capsys, "l2gain", name, *extra, "--delay", ref["r"])
    assert d["status"] == "ok" and d["stable"]
    assert d["l2_gain"] == pytest.approx(ref["l2_gain"], rel=1e-9)
    assert d["peak_frequency"] == pytest.approx(ref["l2_peak_frequency"], abs=1e-6)


# ---------------------------------------------------------------------- simulation
def rk4(rhs, lags, y0, T, dt):
    """y' = rhs(t, y, past) on [0, T], y = y0 on [-H, 0]: fixed-step RK4, every lag a
    multiple of dt, past(s) exact (y0) for s <= 0 and the cubic Hermite interpolant of the
    grid values and slopes after (every stage reads a finished step: each lag >= dt)."""
    for h in lags:
        assert abs(h / dt - round(h / dt)) < 1e-9 and h >= dt - 1e-12
    N = int(round(T / dt))
    Y = np.zeros((N + 1, len(y0)))
    F = np.zeros_like(Y)
    Y[0] = y0

    def past(s):
        if s <= 1e-14:
            return np.asarray(y0, float)
        k = min(int(math.floor(s / dt + 1e-9)), N - 1)
        th = s / dt - k
        if abs(th) < 1e-9:
            return Y[k]
        h00, h10 = (1 + 2 * th) * (1 - th) ** 2, th * (1 - th) ** 2
        h01, h11 = th * th * (3 - 2 * th), th * th * (th - 1)
        return h00 * Y[k] + h01 * Y[k + 1] + dt * (h10 * F[k] + h11 * F[k + 1])

    for n in range(N):
        t, y = n * dt, Y[n]
        k1 = rhs(t, y, past)
        F[n] = k1
        k2 = rhs(t + dt / 2, y + dt / 2 * k1, past)
        k3 = rhs(t + dt / 2, y + dt / 2 * k2, past)
        k4 = rhs(t + dt, y + dt * k3, past)
        Y[n + 1] = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        F[n + 1] = rhs(t + dt, Y[n + 1], past)
    return dt * np.arange(N + 1), Y


def ref_two_delays(r, phi, T, dt):
    def rhs(t, y, past):
        x_r, x_h = past(t - r), past(t - r / 2)
        return np.array([y[1], -4 * y[0] - 0.8 * x_r[1] + math.sin(t),
                         y[0] - y[2] - 1.72 * x_h[2]])
    return rk4(rhs, (r, r / 2), phi, T, dt)


def ref_delayed_input(r, phi, K, T, dt):
    k1, k2 = K

    def rhs(t, y, past):  # u(t - r) = K x(t - r): the history gives it before t = r
        x_r = past(t - r)
        return np.array([y[1], k1 * x_r[0] + k2 * x_r[1] + math.sin(t)])
    return rk4(rhs, (r,), phi, T, dt)


def ref_two_segments(r, phi, T, dt):
    """y = [x, z1, zc, zs]: z1 = int_{t-r}^{t-r/2} x, zc/zs = int_{t-r/2}^t cos/sin(12 s) x."""
    def rhs(t, y, past):
        x, z1, zc, zs = y
        xh, xr = past(t - r / 2)[0], past(t - r)[0]
        c, s_ = math.cos(12 * t), math.sin(12 * t)
        ch, sh = math.cos(12 * (t - r / 2)), math.sin(12 * (t - r / 2))
        kern = c * zc + s_ * zs            # int_{-r/2}^0 cos(12 tau) x(t + tau) dtau
        return np.array([0.395 * x - z1 - 5 * kern + math.sin(t), xh - xr,
                         c * x - ch * xh, s_ * x - sh * xh])
    y0 = [phi, phi * r / 2, phi * math.sin(6 * r) / 12, phi * (math.cos(6 * r) - 1) / 12]
    return rk4(rhs, (r / 2, r), y0, T, dt)


SIMULATIONS = [
    ("two_delays", 0.5, [1.0, -0.5, 0.25], (), lambda: ref_two_delays(0.5, [1.0, -0.5, 0.25],
                                                                      4.0, 1e-3)),
    ("delayed_input_plant", 0.5, [1.0, -0.5],
     ("--gain", json.dumps(paper.DELAYED_INPUT["K"])),
     lambda: ref_delayed_input(0.5, [1.0, -0.5], paper.DELAYED_INPUT["K"][0], 4.0, 1e-3)),
    ("two_segments", 0.3, [1.0], (), lambda: ref_two_segments(0.3, 1.0, 4.0, 1e-3)),
]
#: the largest error allowed against the reference, relative to max |x| (seen: 1.5e-10 at
#: every output time, 4e-11 at t = 0.2, 1, 2, 3, 4; the docs quote the bound)
SIM_TOL = 1e-9


@pytest.mark.parametrize("name, r, phi, extra, ref", SIMULATIONS,
                         ids=[s[0] for s in SIMULATIONS])
def test_simulation_against_an_independent_rk4(capsys, name, r, phi, extra, ref):
    d = cli(capsys, "simulate", name, *extra, "--delay", r, "--until", 4,
            "--history", json.dumps(phi), "--disturbance", json.dumps(["sin(t)"]))
    assert d["status"] == "computed"
    t, x = np.asarray(d["t"]), np.asarray(d["x"])
    ts, Y = ref()
    n = len(phi)
    scale = np.max(np.abs(Y[:, :n]))
    j = np.rint(t / 1e-3).astype(int)  # every output time (step T/500) is a grid point
    assert t.size == 501 and np.max(np.abs(ts[j] - t)) < 1e-12
    err = np.max(np.abs(x - Y[j, :n]), axis=1) / scale
    assert np.max(err) < SIM_TOL, (name, t[np.argmax(err)], np.max(err))
    for target in (0.2, 1.0, 2.0, 3.0, 4.0):  # a few times (tighter: away from breakpoints)
        assert err[int(round(target / 0.008))] < SIM_TOL / 10
    assert d["final_norm"] == pytest.approx(np.linalg.norm(Y[-1, :n]), rel=1e-7)


# ---------------------------------------------------------------------- synthesis
def _closed(name, K, r):
    """(Delta(s) as a batched function, n, c = sup_{Re s >= 0} ||Delta(s) - s I||, Cz, B2)."""
    K = np.asarray(K, float)
    if name == "two_delays":
        A1 = np.array([[0, 1, 0], [-4, 0, 0], [1, 0, -1.0]])
        B1 = np.array([[0], [1], [0.0]])
        A0 = A1 + B1 @ K
        Ar = np.diag([0, -0.8, 0])
        Ah = np.diag([0, 0, -1.72])

        def delta(s):
            s = np.asarray(s)[:, None, None]
            return s * np.eye(3) - A0 - Ar * np.exp(-s * r) - Ah * np.exp(-s * r / 2)
        c = np.linalg.norm(A0, 2) + 0.8 + 1.72
        Cz = np.vstack([[1, 0, 0], [0, 0, 1], 0.1 * K])
        return delta, 3, c, Cz, np.array([[0], [1], [0.0]])
    if name == "delayed_input_plant":
        A1 = np.array([[0, 1], [0, 0.0]])
        BK = np.array([[0], [1.0]]) @ K

        def delta(s):
            s = np.asarray(s)[:, None, None]
            return s * np.eye(2) - A1 - BK * np.exp(-s * r)
        return delta, 2, 1 + np.linalg.norm(BK, 2), np.vstack([[1, 0], 0.1 * K]), \
            np.array([[0], [1.0]])
    # two_segments: Delta(s) = s - 0.395 - K + J1(s) + 5 J2(s) (scalar)
    k = float(K[0, 0])

    def delta(s):
        s = np.asarray(s, complex)
        j1 = np.where(s == 0, r / 2, (np.exp(-s * r / 2) - np.exp(-s * r)) / np.where(
            s == 0, 1, s))
        j2 = 0.0
        for sg in (12j, -12j):  # int_{-r/2}^0 cos(12 tau) e^{s tau} dtau
            u = s + sg
            safe = np.where(u == 0, 1, u)
            j2 = j2 + 0.5 * np.where(u == 0, r / 2, (1 - np.exp(-u * r / 2)) / safe)
        return (s - 0.395 - k + j1 + 5 * j2)[:, None, None]
    return delta, 1, abs(0.395 + k) + r / 2 + 5 * r / 2, np.array([[1.0], [0.1 * k]]), \
        np.array([[1.0]])


def rhp_roots(delta, n, c):
    """Roots of det Delta in Re s > 0 by the argument principle (numpy)."""
    R = max(4 * c, 10.0)
    w = np.linspace(-R, R, int(2 * R / 5e-4) + 1)
    det = np.linalg.det(delta(1j * w))
    assert np.min(np.abs(det)) > 1e-8  # no root on (or very near) the axis
    dphase = np.unwrap(np.angle(det))
    steps = np.abs(np.diff(dphase))
    assert np.max(steps) < 0.5  # the grid resolves the phase
    N = (n * math.pi - (dphase[-1] - dphase[0])) / (2 * math.pi)
    assert abs(N - round(N)) < 0.2
    return int(round(N))


def true_l2_gain(delta, c, Cz, B2):
    def sig(w):
        G = Cz @ np.linalg.solve(delta(np.atleast_1d(1j * w)), B2)
        return np.linalg.svd(G, compute_uv=False)[..., 0]
    bound = np.linalg.norm(Cz, 2) * np.linalg.norm(B2, 2)
    top = 100.0
    ws = np.linspace(0.0, top, 100_001)
    vals = sig(ws)
    i = int(np.argmax(vals))
    best = float(vals[i])
    if i > 0:
        res = minimize_scalar(lambda w: -sig(w)[0], bounds=(ws[i - 1], ws[min(i + 1, ws.size - 1)]),
                              method="bounded", options={"xatol": 1e-12})
        best = max(best, -float(res.fun))
    assert bound / (top - c) < best  # the tail above the grid is below the peak
    return best


SYNTHESIS = [("two_delays", 1.5), ("delayed_input_plant", paper.DELAYED_INPUT["synthesis_delay"]),
             ("two_segments", 0.7)]


@pytest.mark.parametrize("name, r", SYNTHESIS, ids=[s[0] for s in SYNTHESIS])
def test_synthesized_gain_is_stable_and_below_its_gamma(capsys, name, r):
    open_loop = cli(capsys, "roots", name, "--delay", r)
    assert open_loop["status"] != "stable"  # the design has something to do
    d = cli(capsys, "synthesize", name, "--delay", r)
    assert d["certified"] and d["status"] == "certified"
    K, gamma = d["K"], d["gamma"]
    roots = cli(capsys, "roots", name, "--gain", json.dumps(K), "--delay", r)
    assert roots["status"] == "stable" and roots["complete"] and roots["abscissa"] < 0
    gain = cli(capsys, "l2gain", name, "--gain", json.dumps(K), "--delay", r)
    assert gain["status"] == "ok" and gain["l2_gain"] < gamma
    # independently: no root in Re s > 0, and the gain by numpy
    delta, n, c, Cz, B2 = _closed(name, K, r)
    assert rhp_roots(delta, n, c) == 0
    assert true_l2_gain(delta, c, Cz, B2) == pytest.approx(gain["l2_gain"], rel=1e-6)
    assert d["closed_loop_l2_gain"] == pytest.approx(gain["l2_gain"], rel=1e-9)


def test_the_argument_principle_here_sees_the_open_loops_instability():
    """The numpy count used above is not blind: the delayed double integrator with K = 0 at
    r = 2 (u = 0) has the double root 0 on the axis; with the shipped fixed gain beyond its
    margin (r = 1 > 0.728) it counts the pair of roots in Re s > 0."""
    delta, n, c, _, _ = _closed("delayed_input_plant", paper.DELAYED_INPUT["K"], 1.0)
    assert rhp_roots(delta, n, c) == 2
    delta, n, c, _, _ = _closed("two_segments", [[0.0]], 0.7)
    assert rhp_roots(delta, n, c) == 1  # Delta(0) < 0: one real root > 0 (TWO_SEGMENTS)


# ---------------------------------------------------------------------- PIETOOLS Example C
def test_pietools_example_c_certified_at_2_99_and_a_positive_root_at_3_01(capsys, tmp_path):
    d = cli(capsys, "stability", "pietools_c", "--degree", "auto")
    assert d["certified"] and d["status"] == "certified" and d["degree"] >= 1
    text = example_path("pietools_c").read_text()
    assert text.count("A = [[2.99]]") == 1
    variant = tmp_path / "pietools_c_301.toml"
    variant.write_text(text.replace("A = [[2.99]]", "A = [[3.01]]"))
    roots = cli(capsys, "roots", variant)
    assert roots["status"] == "unstable" and roots["abscissa_validated"]
    re0, im0 = roots["roots"][0]
    assert im0 == 0.0 and re0 > 0 and roots["validated"][0]
    # the positive real root of s + 2 - 3.01 e^{-s} + e^{-2 s}, by brentq here
    root = brentq(lambda s: s + 2 - 3.01 * math.exp(-s) + math.exp(-2 * s), 1e-4, 0.1,
                  xtol=1e-16)
    assert re0 == pytest.approx(root, abs=1e-12)
    assert re0 == pytest.approx(paper.PIETOOLS_C["rightmost_root"][3.01], abs=1e-12)
    never = cli(capsys, "stability", variant, "--degree", "auto")
    assert not never["certified"] and never["status"] != "certified"


# ---------------------------------------------------------------------- the page's prose
def _prose_numbers():
    """Numbers with three or more decimals typed into the page (outside the blocks the
    build runs and the system files it includes)."""
    text = re.sub(r"^```python exec=.*?^```", "", PAGE.read_text(), flags=re.S | re.M)
    text = re.sub(r'--8<-- "[^"]+"', "", text)
    return set(re.findall(r"(?<![\d.])\d+\.\d{3,}(?!\d)", text))


def test_every_number_typed_in_the_page_is_checked():
    """Each typed number is a typed table's (recomputed above), a reference of kr.paper at
    its printed digits, a delay the soundness test checks, or an input of the files."""
    tables = {v for mark in ("two_delays LMI windows", "two_segments LMI windows")
              for _, wins in typed_rows(mark).values() for w in wins for v in w}
    refs = {f"{e:.7f}" for w in paper.TWO_DELAYS["windows"] + paper.TWO_SEGMENTS["windows"]
            for e in w} | {f"{paper.DELAYED_INPUT['margin']:.7f}",
                           f"{paper.TWO_SEGMENTS['complex_crossing']['w']:.7f}",
                           repr(paper.PIETOOLS_C["rightmost_root"][3.01])[:18]}
    points = {f"{r:g}" for r in UNSTABLE_POINTS["two_delays"]}
    claims = {"0.643871"}  # certified at degrees 3 and 4 (the typed-windows test)
    inputs = {"0.395"}     # A1 of two_segments
    typed = _prose_numbers()
    assert typed <= tables | refs | points | claims | inputs, \
        sorted(typed - (tables | refs | points | claims | inputs))
    assert "0.5813318" in typed and "0.0049690941414911" in typed and "3.132" in typed
