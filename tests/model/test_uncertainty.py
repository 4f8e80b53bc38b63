"""Linear-fractional uncertainty blocks (eqs 54-57)."""

import numpy as np
import pytest

from krasovskii import DelaySystem
from krasovskii._errors import DimensionError, ValidationError
from krasovskii._interface.files import example_path, read_system_file
from krasovskii._model.uncertainty import Uncertainty


@pytest.fixture(scope="module")
def f422():
    return read_system_file(example_path("example_4_2_2"))


def test_example_4_2_2_blocks(f422):
    unc = f422.uncertainty
    assert [b.on for b in unc.blocks] == ["A1", "B1", "A2", "A3", "B2", "C1", "D1", "C2", "C3", "D2"]
    F, T1, T2, T3 = unc.multipliers()
    assert T1.shape == (20, 20) and np.all(F == 0) and np.all(T2 == 0)
    # Xi_1 of the paper
    assert np.allclose(unc.blocks[0].Xi, [[2.3, 1], [1, 2.4]])
    assert np.allclose(T3[:2, :2], [[-1.75, -0.58], [-0.58, -1.75]])


def test_boundary_samples_satisfy_the_set_with_equality(f422):
    rng = np.random.default_rng(1)
    for blk, d in zip(f422.uncertainty.blocks, f422.uncertainty.sample(rng)):
        # (55) with Lambda = 0: Delta^T Gamma Delta + Xi^{-1} >= 0, singular on the boundary
        Mx = d.T @ blk.Gamma @ d + np.linalg.inv(blk.Xi)
        ev = np.linalg.eigvalsh(0.5 * (Mx + Mx.T))
        assert ev[0] == pytest.approx(0.0, abs=1e-10)
        assert np.all(ev > -1e-10)


def test_perturbed_system_adds_G_delta_H(f422):
    s, unc = f422.system, f422.uncertainty
    deltas = unc.sample(np.random.default_rng(2))
    sp = unc.perturbed(s, deltas)
    b = unc.blocks[3]  # on A3
    assert np.allclose(sp.A3 - s.A3, b.G @ deltas[3] @ b.H)


def scalar_system():
    return DelaySystem(A1=[[-1.0]], B1=[[1.0]], B2=[[1.0]], C1=[[1.0]], D2=[[0.0]])


def test_block_validation_messages():
    s = scalar_system()
    with pytest.raises(ValidationError, match="'on' must be one of"):
        Uncertainty.block(s, on="A9", G=[[1.0]], H=[[1.0]], norm_bound=True)
    with pytest.raises(DimensionError, match=r"G: expected shape \(1, \?\), got \(2, 1\)"):
        Uncertainty.block(s, on="A1", G=[[1.0], [1.0]], H=[[1.0]], norm_bound=True)
    with pytest.raises(DimensionError, match=r"H: expected shape \(\?, 1\), got \(1, 2\)"):
        Uncertainty.block(s, on="A1", G=[[1.0]], H=[[1.0, 2.0]], norm_bound=True)
    with pytest.raises(ValidationError, match="Gamma: expected negative semi-definite"):
        Uncertainty.block(s, on="A1", G=[[1.0]], H=[[1.0]], Xi=[[1.0]], Gamma=[[0.5]])
    with pytest.raises(ValidationError, match="Xi must be positive definite"):
        Uncertainty.block(s, on="A1", G=[[1.0]], H=[[1.0]], Xi=[[-1.0]], Gamma=[[-1.0]])


def test_norm_bound_shortcut_and_well_posedness():
    s = scalar_system()
    b = Uncertainty.block(s, on="A1", G=[[1.0]], H=[[1.0]], norm_bound=True)
    assert b.Xi[0, 0] == 1 and b.Gamma[0, 0] == -1 and b.F[0, 0] == 0
    # |Delta| <= 1 with F = 0.5: 1 - 0.5 Delta never vanishes -> well posed
    Uncertainty.block(s, on="A1", G=[[1.0]], H=[[1.0]], F=[[0.5]], norm_bound=True)
    # F = 2: 1 - 2 Delta = 0 at Delta = 0.5, inside the set -> ill-posed (57)
    with pytest.raises(ValidationError, match="ill-posed"):
        Uncertainty.block(s, on="A1", G=[[1.0]], H=[[1.0]], F=[[2.0]], norm_bound=True)


def test_file_errors(tmp_path):
    base = (example_path("example_4_2_1")).read_text()
    p = tmp_path / "u.toml"
    p.write_text(base + '\n[[uncertainty]]\non = "A1"\nG = [[1, 0], [0, 1]]\n')
    from krasovskii._errors import KrasovskiiError
    with pytest.raises(KrasovskiiError, match="missing field 'H'"):
        read_system_file(p)
    p.write_text(base + '\n[[uncertainty]]\non = "A1"\nG = [[1, 0], [0, 1]]\nH = [[1, 0], [0, 1]]\n'
                 'Xi = [[1, 0], [0, 1]]\nGamma = [[1, 0], [0, -1]]\n')
    with pytest.raises(KrasovskiiError, match="Gamma: expected negative semi-definite"):
        read_system_file(p)
