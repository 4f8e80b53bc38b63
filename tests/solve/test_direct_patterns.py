"""The direct engine's kept sparsity patterns and the sweep judge's certificate screen
(issue 20).  References: scipy's own dense-to-CSC conversion, and the blocks rebuilt by
their builders (the certificate check of every solve)."""

import numpy as np

from krasovskii import LMIJudge, StabilityTest, example_path, read_system_file
from krasovskii._lmi.blocks import NUMPY
from krasovskii._lmi.solve.certificate import block_check
from krasovskii._lmi.solve.clarabel_direct import DirectClarabel
import scipy.sparse as sps


def _example_41():
    return read_system_file(example_path("example_4_1")).system


def test_kept_patterns_give_scipys_matrix_for_every_mask():
    test = StabilityTest(_example_41())
    eng = DirectClarabel(test.program)
    rng = np.random.default_rng(5)
    base = rng.normal(size=(28, 13))
    base[rng.random(base.shape) < 0.4] = 0.0
    for k in range(40):  # the patterns recur, values change (and a value becomes 0)
        A = base * rng.uniform(0.5, 2.0, base.shape)
        if k % 3 == 1:
            A[25, 8] = 0.0
        got = eng._sparse(A).copy()
        want = sps.csc_matrix(A)
        assert np.array_equal(got.indptr, want.indptr)
        assert np.array_equal(got.indices, want.indices)
        assert np.array_equal(got.data, want.data)


def test_affine_form_is_the_builders_block():
    s = _example_41()
    judge = LMIJudge(s, reuse=True)
    assert judge(0.13)[0]  # a certificate to re-check
    test = judge._compiled(0)
    engine = test.solver.direct_engine
    values = judge._last[0]
    x = engine.pack(values)
    for r in np.linspace(0.05, 2.5, 25):
        data = test.lmi_data(float(r))
        prog = test.program_for(data)
        dd = {**prog.constant_data, **data}
        for i, blk in enumerate(prog.blocks):
            got = engine.affine_check(i, x, data)
            if got is None:
                continue
            want = block_check(blk, np.asarray(blk.builder(values, dd, NUMPY), float), 1e-10)
            assert abs(got[0] - want.min_eigenvalue) <= 1e-12 * got[1]


def test_screened_sweep_equals_the_unscreened():
    s = _example_41()
    plain, screened = LMIJudge(s, reuse=False), LMIJudge(s, reuse=True)
    for r in np.concatenate([np.linspace(0.1, 0.17, 15), np.linspace(0.62, 0.69, 15)]):
        a, b = plain(float(r)), screened(float(r))
        assert a[0] == b[0]
        if not b[0]:
            assert a[1] == b[1]  # the same solve, bit for bit
    assert screened.reused >= 1
