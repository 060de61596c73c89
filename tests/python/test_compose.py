"""energyaction.compose.ComposedField: the composition formula, and sampling of an exact product.

Closed form used by the product tests (FM path x_s = (1-s) eps + s x1, Gaussian data N(m, S)):
the velocity is affine in the score of the time-s marginal N(s m, S_s), S_s = s^2 S + (1-s)^2 I,
    v(x, s) = x/s + (1-s)/s * grad log p_s(x),
so the composed velocity v_bi + sum_i w_i lift_i(v_ic - v_iu) is the field of the density whose
time-s score is  score_bi + sum_i w_i lift_i(score_ic - score_iu)  (the x/s terms cancel in each
difference). Choose
  * prior N(m_bi, S_bi) with coupled arms (S_bi correlates the arms' second coordinates),
  * arm i: conditional N(m_ic, S_i) and unconditional N(m_iu, S_i) with the SAME covariance
    S_i = diag(lam, a_i) and means differing along the first coordinate, delta_i = (d_i, 0),
  * the prior's first coordinates independent with variance lam.
Then delta = [w_L delta_L; w_R delta_R] is an eigenvector with eigenvalue lam of both S_bi and
blockdiag(S_L, S_R), hence for every s
    blockdiag(S_i,s)^-1 delta = S_bi,s^-1 delta = delta / (s^2 lam + (1-s)^2),
and the composed score is -S_bi,s^-1 (x - s (m_bi + delta)): exactly the marginal score of
N(m_bi + delta, S_bi), which is also the normalised product p_bi * prod_i (p_ic / p_iu)^w_i.
The sampler therefore targets the product exactly (up to time discretisation): the prior supplies
the coordination (correlation), the conditionals shift the goals.
"""
import math

import numpy as np
import pytest

from energyaction import denoise as D
from energyaction import nn
from energyaction.compose import ComposedField

N = 20000
LAM = 0.3
S_BI = np.array([[LAM, 0, 0, 0], [0, 0.5, 0, 0.35], [0, 0, LAM, 0], [0, 0.35, 0, 0.6]])
M_BI = np.array([0.2, 0.1, -0.1, 0.3])
S_L, S_R = np.diag([LAM, 0.4]), np.diag([LAM, 0.7])
M_LU, M_LC = np.array([0.1, -0.2]), np.array([0.9, -0.2])
M_RU, M_RC = np.array([-0.3, 0.5]), np.array([-1.0, 0.5])
W_L, W_R = 1.5, 0.5
TARGET_MEAN = M_BI + np.concatenate([W_L * (M_LC - M_LU), W_R * (M_RC - M_RU)])


def moments_ok(x, mean, cov, what, mean_bias=0.005, cov_bias=0.01):
    """Within 5 standard errors (mean sqrt(S_ii/N), cov sqrt((S_ii S_jj + S_ij^2)/N)) plus a
    discretisation allowance; the step counts below keep the deterministic bias under it."""
    n = x.shape[0]
    d = np.sqrt(np.diag(cov))
    mean_tol = 5 * d / math.sqrt(n) + mean_bias
    cov_tol = 5 * np.sqrt((np.outer(d, d) ** 2 + cov ** 2) / n) + cov_bias
    mu, c = x.mean(0), np.cov(x, rowvar=False)
    assert np.all(np.abs(mu - mean) <= mean_tol), f"{what}: mean {mu} vs {mean}"
    assert np.all(np.abs(c - cov) <= cov_tol), f"{what}: cov\n{c}\nvs\n{cov}"


class PyEpsArm:
    """Python-implemented diffusion-kind arm: exact VP eps predictors of N(m_c, S) (conditioned)
    and N(m_u, S) (condition dropped), exposed in the common frame (cond_dim 0)."""

    def __init__(self, m_c, m_u, cov):
        self.m_c, self.m_u, self.S = m_c, m_u, cov
        self.dim, self.cond_dim = 2, 0

    def evaluate(self, x, s, cond, use_condition):
        m = self.m_c if use_condition else self.m_u
        s_ = min(max(s, 1e-6), 1 - 1e-6)
        ab = s_ * s_ / (s_ * s_ + (1 - s_) ** 2)
        xk = x * math.sqrt(ab) / s_
        eps = math.sqrt(1 - ab) * (xk - math.sqrt(ab) * m) @ np.linalg.inv(ab * self.S + (1 - ab) * np.eye(2))
        v = (x - eps) / s_
        return x + (1 - s) * v, x - s * v, v


def flow_arm(m_c, m_u, cov):
    return D.ConditionSwitchField(D.GaussianField(m_c, cov), D.GaussianField(m_u, cov))


def diffusion_arm(m_c, m_u, cov, sch):
    return D.ConditionSwitchField(D.GaussianEpsilonField(m_c, cov, sch), D.GaussianEpsilonField(m_u, cov, sch))


SCH = D.DiffusionSchedule(1000, beta_schedule="squaredcos_cap_v2")


def composed(kind):
    left = flow_arm(M_LC, M_LU, S_L)
    if kind == "flow":
        right = flow_arm(M_RC, M_RU, S_R)
    elif kind == "mixed":
        right = diffusion_arm(M_RC, M_RU, S_R, SCH)
    else:  # python diffusion arm
        right = PyEpsArm(M_RC, M_RU, S_R)
    return ComposedField(left, right, prior=D.GaussianField(M_BI, S_BI), w_left=W_L, w_right=W_R)


@pytest.mark.parametrize("kind", ["flow", "mixed", "python_mixed"])
def test_flow_sampler_composes_to_exact_product(kind):
    c = composed(kind)
    assert (c.dim, c.cond_dim) == (4, 0)
    r = D.sample_flow(c, 200, batch_size=N, seed=1)
    moments_ok(r.samples, TARGET_MEAN, S_BI, f"flow sampler, {kind} pair")


@pytest.mark.parametrize("kind", ["flow", "mixed"])
def test_ddim_sampler_composes_to_exact_product(kind):
    r = D.sample_ddim(composed(kind), SCH, 300, batch_size=N, seed=2)
    moments_ok(r.samples, TARGET_MEAN, S_BI, f"ddim sampler, {kind} pair")


def test_default_prior_gives_independent_conditionals():
    # Conditionals and unconditionals with different covariances: default prior cancels the latter.
    left = D.ConditionSwitchField(D.GaussianField(M_LC, S_L), D.GaussianField(M_LU, np.diag([0.9, 0.2])))
    right = D.ConditionSwitchField(D.GaussianEpsilonField(M_RC, S_R, SCH), D.GaussianField(M_RU, np.eye(2)))
    c = ComposedField(left, right)
    assert c.prior is None
    cov = np.zeros((4, 4))
    cov[:2, :2], cov[2:, 2:] = S_L, S_R
    moments_ok(D.sample_flow(c, 200, batch_size=N, seed=3).samples, np.concatenate([M_LC, M_RC]), cov, "default prior")


def test_formula_weights_and_dropped_condition(rng):
    """v = v_bi + w_L lift(v_L(c_L) - v_L(none)) + w_R lift(v_R(c_R) - v_R(none)), checked in NumPy."""
    net_l = nn.Network(s := nn.make_denoiser_spec(3, cond_dim=2, hidden=16, depth=2, time_embed_dim=4), nn.init_weights(s, 1))
    net_r = nn.Network(s := nn.make_denoiser_spec(2, cond_dim=1, hidden=16, depth=2, time_embed_dim=4), nn.init_weights(s, 2))
    net_p = nn.Network(s := nn.make_denoiser_spec(5, hidden=16, depth=2, time_embed_dim=4), nn.init_weights(s, 3))
    left = D.FlowPolicy(net_l)
    right = D.DiffusionPolicy(net_r, D.DiffusionSchedule(100))
    prior = D.FlowPolicy(net_p)
    x, cond = rng.standard_normal((4, 5)), rng.standard_normal((4, 3))
    s = 0.6
    vl_c, vl_u = left.evaluate(x[:, :3], s, cond[:, :2])[2], left.evaluate(x[:, :3], s, use_condition=False)[2]
    vr_c, vr_u = right.evaluate(x[:, 3:], s, cond[:, 2:])[2], right.evaluate(x[:, 3:], s, use_condition=False)[2]
    vp = prior.evaluate(x, s, use_condition=False)[2]

    c = ComposedField(left, right, prior, w_left=0.5, w_right=2.0)
    assert (c.dim, c.cond_dim, c.weights) == (5, 3, (0.5, 2.0))
    expected = vp + np.concatenate([0.5 * (vl_c - vl_u), 2.0 * (vr_c - vr_u)], axis=1)
    x1, eps, v = c.evaluate(x, s, cond)
    np.testing.assert_allclose(v, expected, atol=1e-5)
    np.testing.assert_allclose(x1, x + (1 - s) * v, atol=1e-12)
    np.testing.assert_allclose(eps, x - s * v, atol=1e-12)
    np.testing.assert_allclose(c.evaluate(x, s, use_condition=False)[2], vp, atol=1e-6)  # prior alone
    c.weights = (1.0, -1.0)
    np.testing.assert_allclose(c.evaluate(x, s, cond)[2], vp + np.concatenate([vl_c - vl_u, -(vr_c - vr_u)], axis=1),
                               atol=1e-5)
    # Default prior: uncond + w (cond - uncond) per arm; unit weights give the conditionals.
    d = ComposedField(left, right, w_left=3.0)
    np.testing.assert_allclose(d.evaluate(x, s, cond)[2], np.concatenate([vl_u + 3.0 * (vl_c - vl_u), vr_c], axis=1),
                               atol=1e-5)
    np.testing.assert_allclose(d.evaluate(x, s, use_condition=False)[2], np.concatenate([vl_u, vr_u], axis=1), atol=1e-6)
    assert d.left is left and d.right is right


def test_composed_policies_in_every_sampler():
    spec = lambda d, c: nn.make_denoiser_spec(d, cond_dim=c, hidden=32, depth=4)  # noqa: E731
    left = D.FlowPolicy(nn.Network(spec(10, 8), nn.init_weights(spec(10, 8), 1)))
    sch = D.DiffusionSchedule(100)
    right = D.DiffusionPolicy(nn.Network(spec(10, 8), nn.init_weights(spec(10, 8), 2)), sch)
    prior = D.FlowPolicy(nn.Network(spec(20, 0), nn.init_weights(spec(20, 0), 3)))
    c = ComposedField(left, right, prior)
    cond = np.linspace(-1, 1, 16)
    for batch in (1, 7):
        for r in (D.sample_flow(c, 5, cond=cond, batch_size=batch), D.sample_ddim(c, sch, 5, cond=cond, batch_size=batch),
                  D.sample_ddpm(c, sch, 10, cond=cond, batch_size=batch)):
            assert r.samples.shape == (batch, 20) and np.all(np.isfinite(r.samples)) and r.field_evaluations == r.steps
    # Batch 1 and batched paths agree.
    x0 = D.standard_normal(3, 20, seed=4)
    a = D.sample_flow(c, 5, cond=cond, x0=x0).samples
    b = np.vstack([D.sample_flow(c, 5, cond=cond, x0=x0[i:i + 1]).samples for i in range(3)])
    np.testing.assert_allclose(a, b, atol=1e-4)


def test_prior_interval_uses_the_prior_up_to_prior_until_only():
    spec = lambda d, c: nn.make_denoiser_spec(d, cond_dim=c, hidden=32, depth=2)  # noqa: E731
    left = D.FlowPolicy(nn.Network(spec(10, 8), nn.init_weights(spec(10, 8), 1)))
    right = D.FlowPolicy(nn.Network(spec(10, 8), nn.init_weights(spec(10, 8), 2)))
    prior = D.FlowPolicy(nn.Network(spec(20, 0), nn.init_weights(spec(20, 0), 3)))
    with_prior, without = ComposedField(left, right, prior), ComposedField(left, right)
    c = ComposedField(left, right, prior, prior_until=0.4)
    assert with_prior.prior_until == 1.0 and c.prior_until == 0.4
    x, cond = D.standard_normal(2, 20, seed=5), np.linspace(-1, 1, 16)[None].repeat(2, 0)
    for s in (0.0, 0.4, 0.41, 0.8):
        ref = with_prior if s <= 0.4 else without
        np.testing.assert_array_equal(c.evaluate(x, s, cond, True)[2], ref.evaluate(x, s, cond, True)[2])
    c.prior_until = 1.0
    np.testing.assert_array_equal(c.evaluate(x, 0.8, cond, True)[2], with_prior.evaluate(x, 0.8, cond, True)[2])
    for bad in (-0.5, 1.01, float("nan")):
        with pytest.raises(ValueError, match="^prior_until"):
            ComposedField(left, right, prior, prior_until=bad)
        with pytest.raises(ValueError, match="^prior_until"):
            c.prior_until = bad


def test_python_arm_exception_propagates_through_composition():
    class Broken(PyEpsArm):
        def evaluate(self, x, s, cond, use_condition):
            raise ZeroDivisionError("arm exploded")

    c = ComposedField(flow_arm(M_LC, M_LU, S_L), Broken(M_RC, M_RU, S_R), prior=D.GaussianField(M_BI, S_BI))
    with pytest.raises(ZeroDivisionError, match="arm exploded"):
        D.sample_flow(c, 3, batch_size=2)


def test_bad_arguments():
    left, right = flow_arm(M_LC, M_LU, S_L), flow_arm(M_RC, M_RU, S_R)
    with pytest.raises(ValueError, match="^prior"):
        ComposedField(left, right, prior=D.GaussianField(M_LC, S_L))
    with pytest.raises(ValueError, match="^left"):
        ComposedField(None, right)
    with pytest.raises(ValueError, match="^right"):
        ComposedField(left, None)
    with pytest.raises(ValueError, match="^field"):
        ComposedField(left, object())
    with pytest.raises(ValueError, match="^w_left"):
        ComposedField(left, right, w_left=float("nan"))
    c = ComposedField(left, right)
    with pytest.raises(ValueError, match="^w_right"):
        c.set_weights(1.0, "2")
    with pytest.raises(ValueError, match="^x"):
        c.evaluate(np.zeros((2, 3)), 0.5)
    with pytest.raises(ValueError, match="^unconditioned"):
        D.ConditionSwitchField(D.GaussianField(M_LC, S_L), D.GaussianField(M_BI, S_BI))
