"""What the direct engine remembers between the steps of one sweep evaluation (issue 20):
the screened block's contraction and the parameters reused by the build, the template of
the conic data, the variables unpacked by one scatter, the 1 x 1 block check in float
arithmetic and the small-program settings made once.  References: the conic data
assembled here from the blocks' coefficients, the variables placed coordinate by
coordinate, LAPACK's eigvalsh, and a solve with options of its own."""

import math

import numpy as np

from krasovskii import LMIJudge, StabilityTest, example_path, read_system_file
from krasovskii._lmi.solve.certificate import block_check
from krasovskii._lmi.solve.clarabel_direct import DirectClarabel


def _example_41():
    return read_system_file(example_path("example_4_1")).system


def _judge_engine():
    judge = LMIJudge(_example_41(), reuse=True)
    assert judge(0.13)[0]  # a certificate (and the tables) to work with
    test = judge._compiled(0)
    return judge, test, test.solver.direct_engine


def _assembled(engine, coeffs, strict_margin):
    """(A, b) of the blocks' coefficients by the svec map, row block by row block."""
    rows_A, rows_b = [], []
    for blk, B0, Bk in coeffs:
        k = B0.shape[0]
        iu, ju = np.triu_indices(k)
        order = np.lexsort((iu, ju))  # column by column: (0,0), (0,1), (1,1), ...
        iu, ju = iu[order], ju[order]
        sc = np.where(iu == ju, 1.0, math.sqrt(2.0))
        sgn = float(blk.sign)
        b = sgn * 0.5 * (B0[iu, ju] + B0[ju, iu]) * sc
        A = np.zeros((iu.size, engine.nx))
        A[:, :engine.nvar] = (-sgn * 0.5 * sc[:, None]) * (Bk[:, iu, ju] + Bk[:, ju, iu]).T
        if blk.strict:
            if engine.margin_index is not None:
                A[:, engine.margin_index] = (iu == ju)
            else:
                b = b - strict_margin * (iu == ju)
        rows_A.append(A)
        rows_b.append(b)
    return np.vstack(rows_A), np.concatenate(rows_b)


def test_build_after_the_screen_is_the_plain_build_and_the_assembly():
    judge, test, engine = _judge_engine()
    x = engine.pack(judge._last[0])
    sm = test.solver.strict_margin
    for r in np.linspace(0.05, 2.5, 12):
        data = test.lmi_data(float(r))
        engine._cmemo = {}
        q0, A0, b0, _ = engine.build(data, sm)
        engine.affine_check(0, x, data)  # the screen: its contraction kept for the build
        assert 0 in engine._cmemo
        q1, A1, b1, _ = engine.build(data, sm)
        for u, v in ((q0, q1), (A0, A1), (b0, b1)):
            assert u.tobytes() == v.tobytes()
        # the template's rows and the filled ones against the assembly from the blocks
        A2, b2 = _assembled(engine, engine.last_coeffs, sm)
        n = A2.shape[0]
        assert np.array_equal(A1[:n], A2) and np.array_equal(b1[:n], b2)


def test_the_screens_contraction_is_not_used_for_other_data():
    judge, test, engine = _judge_engine()
    x = engine.pack(judge._last[0])
    sm = test.solver.strict_margin
    d1, d2 = test.lmi_data(0.4), test.lmi_data(0.9)
    engine.affine_check(0, x, d1)
    got = engine.build(d2, sm)
    engine._cmemo = {}
    want = engine.build(d2, sm)
    for u, v in zip(got[:3], want[:3]):
        assert u.tobytes() == v.tobytes()


def test_unpack_places_every_coordinate():
    _, test, engine = _judge_engine()
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=engine.nx)
        values = engine.unpack(x)
        for v in engine.program.variables:
            X = values[v.name]
            assert X.shape == tuple(v.shape) and X.flags.c_contiguous
            want = np.zeros(v.shape)
            for k, (i, j) in enumerate(v.coordinates()):
                want[i, j] = x[engine.offsets[v.name] + k]
                if v.symmetric:
                    want[j, i] = want[i, j]
            assert np.array_equal(X, want)
        assert np.array_equal(engine.pack(values), x[:engine.nvar])


class _Blk:
    name, equation, strict = "S", "(49)", True

    def __init__(self, sign):
        self.sign = sign


def test_a_scalar_block_is_checked_as_lapack_would():
    rng = np.random.default_rng(11)
    vals = list(rng.normal(size=200) * 10.0 ** rng.integers(-300, 300, 200))
    vals += [0.0, -0.0, 1e-320, -5e-324, 1.7e308, -1.7e308, np.inf, -np.inf, np.nan, 1.0]
    for sign in (1, -1):
        blk = _Blk(sign)
        for b in vals:
            got = block_check(blk, np.array([[b]]), 1e-10)
            # the general path of block_check, written out with LAPACK's eigvalsh
            B = np.array([[b]])
            with np.errstate(all="ignore"):
                asym = float(np.abs(B - B.T).max())
                Bs = (0.5 * sign) * (B + B.T)
                scale = max(1.0, float(np.abs(Bs).max()))
                ev = float(np.linalg.eigvalsh(Bs)[0])
            if asym > 1e-8 * scale:
                ev = -np.inf
            want = ev - 1e-10 * scale
            assert np.array(got.min_eigenvalue).tobytes() == np.array(want).tobytes(), b
            assert np.array(got.asymmetry).tobytes() == np.array(asym).tobytes()
            assert got.size == 1 and type(got.min_eigenvalue) is float


def test_options_are_not_replaced_by_the_kept_settings():
    test = StabilityTest(_example_41())
    engine = DirectClarabel(test.program)
    data = test.lmi_data(0.13)
    sm = test.solver.strict_margin
    first = engine.solve(data, strict_margin=sm, options=None)
    assert first.solver_status == "Solved" and engine._settings_small is not None
    capped = engine.solve(data, strict_margin=sm, options={"max_iter": 1})
    assert capped.solver_status == "MaxIterations"
    again = engine.solve(data, strict_margin=sm, options=None)
    assert again.solver_status == "Solved" and again.margin == first.margin
