"""energy.landscape: shapes, pointwise agreement with TotalEnergy.evaluate, argument errors."""
import numpy as np
import pytest

import energyaction.denoise as dn
from energyaction import action, energy, kinematics


@pytest.fixture(scope="module")
def total_and_cond():
    codec = action.BimanualCodec()
    down = [1.0, 0.0, 0.0, 0.0]
    a = np.array([0.5, 0.1, 0.3, *down, 1.0, 0.5, -0.1, 0.3, *down, 1.0])
    x = codec.encode(a)
    left = dn.GaussianField(x[:10], 0.05 ** 2 * np.eye(10))
    right = dn.GaussianField(x[10:], 0.05 ** 2 * np.eye(10))
    total = energy.TotalEnergy(energy.CompositionalEnergy(left, right), energy.CoordinationEnergy(), codec)
    history = energy.pad_history(np.stack([a - 0.02, a - 0.01]))
    cond = energy.guided_condition(np.zeros((1, 0)), history, np.concatenate([kinematics.HOME_Q, kinematics.HOME_Q]))
    return total, cond[0], a


def test_shapes_and_pointwise_values(total_and_cond):
    total, cond, a = total_and_cond
    v0 = np.linspace(-0.1, 0.25, 6)
    v1 = np.linspace(-0.3, 0.1, 4)
    L = energy.landscape(total, a, cond, "left.y", v0, "right.y", v1, chunk=5)
    assert (L.axis0, L.axis1) == (1, 9)
    for arr in [L.total, L.comp, L.coord] + list(L.terms.values()):
        assert arr.shape == (4, 6)
    assert set(L.terms) == set(energy.TERM_NAMES)
    grid = np.tile(a, (24, 1))
    grid[:, 1] = np.tile(v0, 4)
    grid[:, 9] = np.repeat(v1, 6)
    ref = total.evaluate(total.codec.encode(grid), cond)
    np.testing.assert_allclose(L.total.reshape(-1), ref.total, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(L.comp.reshape(-1), ref.comp, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(L.coord.reshape(-1), ref.coord, rtol=1e-12, atol=1e-15)
    for k, name in enumerate(energy.TERM_NAMES):
        np.testing.assert_allclose(L.terms[name].reshape(-1), ref.terms[:, k], rtol=1e-12, atol=1e-15)
    # E_comp is lowest at the policies' means (left.y = 0.1, right.y = -0.1 lie on the grid axes' span)
    i, j = np.unravel_index(np.argmin(L.comp), L.comp.shape)
    assert abs(v0[j] - 0.1) <= 0.07 and abs(v1[i] + 0.1) <= 0.07
    assert L.quantity("ee") is L.terms["ee"]


def test_bad_arguments(total_and_cond):
    total, cond, a = total_and_cond
    v = np.linspace(0, 1, 3)
    with pytest.raises(ValueError, match=r"^axis1: expected an axis different"):
        energy.landscape(total, a, cond, 1, v, "left.y", v)
    with pytest.raises(ValueError, match=r"^axis0:"):
        energy.landscape(total, a, cond, 16, v, 1, v)
    with pytest.raises(ValueError, match=r"^values1:"):
        energy.landscape(total, a, cond, 0, v, 1, [])
    with pytest.raises(ValueError, match=r"^cond:"):
        energy.landscape(total, a, cond[:-1], 0, v, 1, v)
    with pytest.raises(ValueError, match=r"^energy:"):
        energy.landscape("total", a, cond, 0, v, 1, v)
    L = energy.landscape(total, a, cond, 0, v, 1, v)
    with pytest.raises(ValueError, match=r"^quantity:"):
        L.quantity("speed")
