"""energyaction.action: codec round trips, Jacobian vs finite differences, bounds, errors."""
import numpy as np
import pytest

from energyaction import action


def random_actions(rng, n, arms=1):
    a = np.zeros((n, 8 * arms))
    for k in range(arms):
        o = 8 * k
        a[:, o:o + 3] = rng.uniform([0.25, -0.6, 0.0], [0.75, 0.6, 0.6], size=(n, 3))
        q = rng.normal(size=(n, 4))
        a[:, o + 3:o + 7] = q / np.linalg.norm(q, axis=1, keepdims=True)
        a[:, o + 7] = rng.uniform(size=n)
    return a


def quat_to_matrix(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_default_boxes_are_base_relative():
    np.testing.assert_allclose(action.DEFAULT_BOX_LOWER, [-0.1, -1.0, -0.1])
    np.testing.assert_allclose(action.DEFAULT_BOX_UPPER, [0.9, 1.0, 0.9])
    c = action.BimanualCodec()
    np.testing.assert_allclose(c.left.lower, action.LEFT_BASE + action.DEFAULT_BOX_LOWER)
    np.testing.assert_allclose(c.right.upper, action.RIGHT_BASE + action.DEFAULT_BOX_UPPER)
    # the same point relative to each base gets the same internal position
    a = np.zeros(16)
    a[0:3] = [0.5, 0.37 + 0.1, 0.3]
    a[8:11] = [0.5, -0.37 + 0.1, 0.3]
    a[6] = a[14] = 1.0
    x = c.encode(a)
    assert x.shape == (20,)
    np.testing.assert_allclose(x[0:3], x[10:13], atol=1e-15)
    np.testing.assert_allclose(x[0:3], [0.2, 0.1, -0.2], atol=1e-12)


def test_round_trip_and_r6(rng):
    c = action.ArmCodec(base=[0.0, 0.37, 0.0])
    a = random_actions(rng, 300)
    x = c.encode(a)
    assert x.shape == (300, 10)
    for k in range(5):
        R = quat_to_matrix(a[k, 3:7])
        np.testing.assert_allclose(x[k, 3:6], R[:, 0], atol=1e-12)
        np.testing.assert_allclose(x[k, 6:9], R[:, 1], atol=1e-12)
    np.testing.assert_allclose(x[:, 9], 2 * a[:, 7] - 1)
    b = c.decode(x)
    np.testing.assert_allclose(b[:, :3], a[:, :3], atol=1e-12)
    np.testing.assert_allclose(b[:, 7], a[:, 7], atol=1e-14)
    np.testing.assert_allclose(np.abs(np.sum(b[:, 3:7] * a[:, 3:7], axis=1)), 1.0, atol=1e-12)
    assert np.all(b[:, 6] >= 0)


def test_bimanual_round_trip_and_projection(rng):
    c = action.BimanualCodec()
    a = random_actions(rng, 50, arms=2)
    b = c.decode(c.encode(a))
    np.testing.assert_allclose(b[:, [0, 1, 2, 8, 9, 10]], a[:, [0, 1, 2, 8, 9, 10]], atol=1e-12)
    # arbitrary internal vectors decode to unit quaternions and re-encode onto the projection
    x = rng.normal(size=(100, 20)) * 2
    d = c.decode(x)
    np.testing.assert_allclose(np.linalg.norm(d[:, 3:7], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(c.decode(c.encode(d)), d, atol=1e-12)


def test_decode_jacobian_matches_central_differences(rng):
    c = action.BimanualCodec()
    h = 1e-6
    x = rng.normal(size=(10, 20))
    J = c.decode_jacobian(x)
    assert J.shape == (10, 16, 20)
    for b in range(10):
        d = c.decode(x[b])
        if min(d[6], d[14]) < 1e-3:  # quaternion sign flips at w = 0
            continue
        fd = np.empty((16, 20))
        for k in range(20):
            e = np.zeros(20)
            e[k] = h
            fd[:, k] = (c.decode(x[b] + e) - c.decode(x[b] - e)) / (2 * h)
        np.testing.assert_allclose(J[b], fd, atol=1e-7)
    g = rng.normal(size=(10, 16))
    np.testing.assert_allclose(c.decode_vjp(x, g), np.einsum("bij,bi->bj", J, g), atol=1e-12)


def test_bad_input_raises_value_error_naming_argument():
    c = action.ArmCodec()
    with pytest.raises(ValueError, match=r"^action: expected shape"):
        c.encode(np.zeros((2, 7)))
    with pytest.raises(ValueError, match=r"^action: quaternion of row 0"):
        c.encode(np.zeros(8))
    with pytest.raises(ValueError, match=r"^x: expected finite"):
        c.decode(np.full(10, np.nan))
    with pytest.raises(ValueError, match=r"^upper:"):
        action.ArmCodec([0, 0, 0], [1, 0, 1])
    with pytest.raises(ValueError, match=r"^lower:"):
        action.ArmCodec([0, 0, 0])
    with pytest.raises(ValueError, match=r"^left:"):
        action.BimanualCodec(left="nope")
    with pytest.raises(ValueError, match=r"^grad_action:"):
        action.BimanualCodec().decode_vjp(np.zeros((2, 20)), np.zeros((3, 16)))
