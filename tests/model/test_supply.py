"""Supply rates (eqs 4-7)."""

import numpy as np
import pytest

from krasovskii._errors import DimensionError, ValidationError
from krasovskii._model.supply import SupplyRate


def test_l2_matrices_give_gain_gamma():
    s = SupplyRate.l2_gain(0.5)
    J1inv, J2, J3 = s.matrices(2, 3)
    # -s(z, w) = z^T J1inv z + 2 z^T J2 w + w^T J3 w = |z|^2/gamma - gamma |w|^2 (eq 6)
    z, w = np.array([1.0, 2.0]), np.array([0.5, -1.0, 2.0])
    val = z @ J1inv @ z + 2 * z @ J2 @ w + w @ J3 @ w
    assert val == pytest.approx(z @ z / 0.5 - 0.5 * w @ w)
    assert SupplyRate.l2_gain().minimizes_gamma and not s.minimizes_gamma


def test_passivity_and_sector_quadratic_forms():
    z, w = np.array([1.0, -2.0]), np.array([0.3, 0.7])
    J1inv, J2, J3 = SupplyRate.passivity().matrices(2, 2)
    assert np.all(J1inv == 0) and np.all(J3 == 0)
    assert z @ J1inv @ z + 2 * z @ J2 @ w + w @ J3 @ w == pytest.approx(-2 * z @ w)
    a, b = -0.5, 2.0
    J1inv, J2, J3 = SupplyRate.sector(a, b).matrices(2, 2)
    val = z @ J1inv @ z + 2 * z @ J2 @ w + w @ J3 @ w
    assert val == pytest.approx((z - a * w) @ (z - b * w))


@pytest.mark.parametrize("kind", ["passivity", "sector"])
def test_square_supplies_need_m_equal_q(kind):
    s = SupplyRate.passivity() if kind == "passivity" else SupplyRate.sector(0, 1)
    with pytest.raises(DimensionError, match="needs m = q, got m=2, q=3"):
        s.check_dimensions(2, 3)


def test_general_supply_validation():
    with pytest.raises(ValidationError, match="J1inv: expected positive semi-definite"):
        SupplyRate.general([[-1.0]], [[0.0]], [[0.0]])
    with pytest.raises(ValidationError, match="J3: expected a symmetric matrix"):
        SupplyRate.general(np.eye(2), np.zeros((2, 2)), [[0.0, 1.0], [0.0, 0.0]])
    s = SupplyRate.general(np.eye(2), np.zeros((2, 1)), [[-1.0]])
    with pytest.raises(DimensionError, match="expected J1inv"):
        s.check_dimensions(3, 1)


def test_from_dict_errors_and_types():
    assert SupplyRate.from_dict({"type": "l2"}, m=2, q=2).minimizes_gamma
    assert SupplyRate.from_dict({"type": "l2", "gamma": 0.3}, m=2, q=2).gamma == 0.3
    assert SupplyRate.from_dict({"type": "sector", "alpha": 0, "beta": 1}, m=1, q=1).kind == "sector"
    with pytest.raises(ValidationError, match="type: expected 'l2', 'passivity' or 'sector'"):
        SupplyRate.from_dict({"type": "hinf"}, m=1, q=1)
    with pytest.raises(ValidationError, match="needs alpha and beta"):
        SupplyRate.from_dict({"type": "sector", "alpha": 0}, m=1, q=1)
    with pytest.raises(ValidationError, match="unknown field"):
        SupplyRate.from_dict({"type": "l2", "gama": 1}, m=1, q=1)
    with pytest.raises(ValidationError, match="alpha <= beta"):
        SupplyRate.sector(2, 1)
    with pytest.raises(ValidationError, match="positive"):
        SupplyRate.l2_gain(-1)
    with pytest.raises(DimensionError, match="needs an output z and a disturbance w"):
        SupplyRate.l2_gain().check_dimensions(0, 1)
