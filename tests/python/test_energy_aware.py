"""Energy-aware denoising from Python: Algorithm 1 step table, Algorithm 2 bounds, calibration."""
import numpy as np
import pytest

import energyaction.denoise as dn
from energyaction import action, compose, energy, kinematics


class CondGaussian:
    """Python field: exact FM field of N(mean + A c, sigma^2 I) (N(mean, I) with the condition dropped)."""

    def __init__(self, mean, sigma=0.05):
        self.mean = np.asarray(mean, float)
        self.A = np.zeros((10, 2))
        self.A[0, 0] = self.A[1, 1] = 0.3
        self.s2 = sigma ** 2
        self.dim, self.cond_dim = 10, 2

    def evaluate(self, x, s, cond, use_condition):
        m = self.mean + (cond @ self.A.T if use_condition else 0.0)
        s2 = self.s2 if use_condition else 1.0
        den = s * s * s2 + (1 - s) ** 2
        c = x - s * m
        x1 = m + s * s2 / den * c
        eps = (1 - s) / den * c
        return x1, eps, x1 - eps


@pytest.fixture(scope="module")
def setup():
    codec = action.BimanualCodec()
    down = [1.0, 0.0, 0.0, 0.0]
    target = np.array([0.5, 0.1, 0.3, *down, 1.0, 0.5, -0.1, 0.3, *down, 1.0])
    x_t = codec.encode(target)
    left, right = CondGaussian(x_t[:10]), CondGaussian(x_t[10:])
    comp = compose.ComposedField(left, right)
    coord = energy.CoordinationEnergy()
    total = energy.TotalEnergy(energy.CompositionalEnergy(left, right), coord, codec)
    history = energy.pad_history(target[None])
    joints = np.concatenate([kinematics.HOME_Q, kinematics.HOME_Q])
    return comp, total, history, joints


def observations(setup, n, seed):
    comp, total, history, joints = setup
    cond = np.random.default_rng(seed).normal(size=(n, 4)) * 0.5
    return cond, energy.guided_condition(cond, history, joints)


TABLE = [(-1.0, 1), (1.99, 1), (2.0, 1), (2.49, 1), (2.5, 2), (3.5, 3), (4.0, 3), (5.5, 5), (6.0, 5),
         (7.0, 5), (float("inf"), 5), (float("nan"), 5)]


@pytest.mark.parametrize("e,k", TABLE)
def test_adaptive_step_count_table(e, k):
    assert energy.adaptive_step_count(e, tau_low=2.0, tau_high=6.0, k_max=5) == k


def test_adaptive_step_count_rejects_bad_thresholds():
    with pytest.raises(ValueError, match=r"^tau_high:"):
        energy.adaptive_step_count(1.0, tau_low=3.0, tau_high=2.0)
    with pytest.raises(ValueError, match=r"^k_max:"):
        energy.adaptive_step_count(1.0, k_max=0)


def test_k_min_floors_both_algorithms(setup):
    assert energy.adaptive_step_count(-1.0, tau_low=2.0, tau_high=6.0, k_max=11, k_min=3) == 3
    assert energy.adaptive_step_count(4.0, tau_low=2.0, tau_high=6.0, k_max=11, k_min=3) == 7
    with pytest.raises(ValueError, match=r"^k_min:"):
        energy.adaptive_step_count(1.0, k_max=5, k_min=6)
    with pytest.raises(ValueError, match=r"^k_min:"):
        energy.adaptive_step_count(1.0, k_max=5, k_min=0)
    comp, total, _, _ = setup
    cond, ecd = observations(setup, 12, 4)
    easy = energy.sample_adaptive(comp, total, cond=cond, energy_cond=ecd, tau_low=1e12, tau_high=1e12, k_max=8, k_min=4)
    np.testing.assert_array_equal(easy.steps, 4)
    np.testing.assert_allclose(easy.samples, dn.sample_flow(comp, 4, cond=cond).samples, atol=1e-12)
    stop = energy.sample_early_stop(comp, total, cond=cond, energy_cond=ecd, tau_low=1e12, k_max=8, k_min=3)
    np.testing.assert_array_equal(stop.steps, 3)
    with pytest.raises(ValueError, match=r"^k_min:"):
        energy.sample_early_stop(comp, total, cond=cond, energy_cond=ecd, tau_low=1.0, k_max=4, k_min=5)


def test_adaptive_sampler_maps_energies_to_steps(setup):
    comp, total, _, _ = setup
    cond, ecd = observations(setup, 24, 1)
    cal = energy.calibrate_thresholds(comp, total, cond, ecd, q_low=0.3, q_high=0.7)
    r = energy.sample_adaptive(comp, total, cond=cond, energy_cond=ecd, seed=3, tau_low=cal.tau_low,
                           tau_high=cal.tau_high, k_max=5)
    assert isinstance(r, energy.EnergyAwareResult)
    e0 = np.array([t[0] for t in r.energy_trace])
    expected = [energy.adaptive_step_count(e, cal.tau_low, cal.tau_high, 5) for e in e0]
    np.testing.assert_array_equal(r.steps, expected)
    np.testing.assert_array_equal(r.field_evaluations, r.steps)
    np.testing.assert_array_equal(r.energy_evaluations, 1)
    assert len(set(expected)) >= 3
    for b in range(24):
        ref = dn.sample_flow(comp, int(r.steps[b]), x0=dn.standard_normal(24, 20, 3)[b:b + 1], cond=cond[b])
        np.testing.assert_allclose(r.samples[b], ref.samples[0], atol=1e-12)
        assert r.trajectory[b].shape == (r.steps[b] + 1, 20)
        assert r.term_trace[b].shape == (1, 9)
    # with x1_hat(x0, 0) the conditional mean, the initial energies equal the calibration's
    np.testing.assert_allclose(np.sort(e0), np.sort(cal.energies), rtol=1e-10)


def test_early_stop_bounds_and_linear_cost(setup):
    comp, total, _, _ = setup
    cond, ecd = observations(setup, 20, 2)
    easy = energy.sample_early_stop(comp, total, cond=cond, energy_cond=ecd, tau_low=1e12, k_max=5)
    np.testing.assert_array_equal(easy.steps, 1)
    assert easy.batched_field_calls == 1
    hard = energy.sample_early_stop(comp, total, cond=cond, energy_cond=ecd, tau_low=-1e300, k_max=5)
    np.testing.assert_array_equal(hard.steps, 5)
    np.testing.assert_allclose(hard.samples, dn.sample_flow(comp, 5, cond=cond).samples, atol=1e-12)
    all_e = np.concatenate(hard.energy_trace)
    for k_max in (2, 5, 9):
        r = energy.sample_early_stop(comp, total, cond=cond, energy_cond=ecd, tau_low=float(np.quantile(all_e, 0.5)),
                                 k_max=k_max)
        assert r.steps.max() <= k_max and r.steps.min() >= 1
        np.testing.assert_array_equal(r.field_evaluations, r.steps)
        np.testing.assert_array_equal(r.energy_evaluations, r.steps)
        assert r.field_evaluations.sum() == sum(len(t) for t in r.energy_trace)
        assert r.batched_field_calls <= k_max
    assert r.mean_steps < 9


def test_calibrate_thresholds_quantiles(setup):
    comp, total, _, _ = setup
    cond, ecd = observations(setup, 30, 5)
    cal = energy.calibrate_thresholds(comp, total, cond, ecd, samples_per_observation=2, seed=9)
    assert cal.energies.shape == (60,)
    assert cal.tau_low == pytest.approx(np.quantile(cal.energies, 0.5), rel=1e-12)
    assert cal.tau_high == pytest.approx(np.quantile(cal.energies, 0.9), rel=1e-12)
    cal2 = energy.calibrate_thresholds(comp, total, cond, ecd, samples_per_observation=2, seed=9, q_low=0.25, q_high=0.75)
    assert cal2.tau_low == pytest.approx(np.quantile(cal.energies, 0.25), rel=1e-12)
    assert energy.quantile([4, 1, 3, 2], 0.9) == pytest.approx(np.quantile([4, 1, 3, 2], 0.9))
    with pytest.raises(ValueError, match=r"^q_high:"):
        energy.calibrate_thresholds(comp, total, cond, ecd, q_low=0.9, q_high=0.5)
    with pytest.raises(ValueError, match=r"^energy_cond: required"):
        energy.calibrate_thresholds(comp, total, cond)


def test_guided_field_with_energy_aware_sampler_uses_cond_as_energy_cond(setup):
    comp, total, history, joints = setup
    cond, ecd = observations(setup, 6, 7)
    guided = energy.GuidedField(comp, total.coordination)
    r = energy.sample_early_stop(guided, total, cond=ecd, tau_low=-1e300, k_max=3)  # energy_cond defaults to cond
    assert r.samples.shape == (6, 20)
    with pytest.raises(ValueError, match=r"^energy_cond: required"):
        energy.sample_adaptive(comp, total, cond=cond)
    with pytest.raises(ValueError, match=r"^energy:"):
        energy.sample_adaptive(comp, "total", cond=cond)
