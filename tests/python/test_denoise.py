"""energyaction.denoise: schedules, textbook step formulas, exact Gaussian sampling, Python fields,
policies, validation and determinism."""
import math

import numpy as np
import pytest

from energyaction import denoise as D
from energyaction import nn


# ---------------------------------------------------------------------- helpers
def moments_ok(x, mean, cov, what, mean_bias=0.005, cov_bias=0.01):
    """Sample mean/cov within 5 standard errors plus a discretisation allowance.

    Standard errors for N samples: mean_i sqrt(S_ii/N); cov_ij sqrt((S_ii S_jj + S_ij^2)/N)."""
    n = x.shape[0]
    mu = x.mean(0)
    c = np.cov(x, rowvar=False)
    d = np.sqrt(np.diag(cov))
    mean_tol = 5 * d / math.sqrt(n) + mean_bias
    cov_tol = 5 * np.sqrt((np.outer(d, d) ** 2 + cov ** 2) / n) + cov_bias
    assert np.all(np.abs(mu - mean) <= mean_tol), f"{what}: mean {mu} vs {mean} (tol {mean_tol})"
    assert np.all(np.abs(c - cov) <= cov_tol), f"{what}: cov {c} vs {cov} (tol {cov_tol})"


class NumpyGaussianField:
    """Exact FM field of N(m, S) written in NumPy (a Python-implemented field)."""

    def __init__(self, mean, cov):
        self.m = np.asarray(mean, float)
        self.S = np.asarray(cov, float)
        self.dim = self.m.size
        self.cond_dim = 0
        self.calls = 0

    def evaluate(self, x, s, cond, use_condition):
        self.calls += 1
        I = np.eye(self.dim)
        St = s * s * self.S + (1 - s) ** 2 * I
        d = np.linalg.solve(St, (x - s * self.m).T).T
        x1 = self.m + s * d @ self.S
        eps = (1 - s) * d
        return x1, eps, x1 - eps


class NumpyGaussianEpsField:
    """Exact VP eps predictor of N(m, S) on a schedule, exposed in the common frame from Python
    (matching SNR level computed here independently of the C++ mapping)."""

    def __init__(self, mean, cov):
        self.m = np.asarray(mean, float)
        self.S = np.asarray(cov, float)
        self.dim = self.m.size
        self.cond_dim = 0

    def evaluate(self, x, s, cond, use_condition):
        s = min(max(s, 1e-6), 1 - 1e-6)
        ab = s * s / (s * s + (1 - s) ** 2)  # sqrt(ab/(1-ab)) = s/(1-s)
        xk = x * math.sqrt(ab) / s
        P = np.linalg.inv(ab * self.S + (1 - ab) * np.eye(self.dim))
        eps = math.sqrt(1 - ab) * (xk - math.sqrt(ab) * self.m) @ P
        x1 = (x - (1 - s) * eps) / s
        return x1, eps, (x - eps) / s


M2 = np.array([0.6, -0.4])
S2 = np.array([[0.3, 0.2], [0.2, 0.5]])


# ---------------------------------------------------------------------- schedules
def test_linear_schedule_matches_numpy():
    sch = D.DiffusionSchedule(1000)
    betas = np.linspace(1e-4, 0.02, 1000)
    np.testing.assert_allclose(sch.betas, betas, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sch.alphas, 1 - betas, atol=1e-15)
    np.testing.assert_allclose(sch.alpha_bars, np.cumprod(1 - betas), rtol=1e-12)
    assert sch.alpha_bar(-1) == 1.0
    assert sch.num_train_steps == 1000 and sch.beta_schedule == "linear"


def test_squaredcos_schedule_matches_improved_ddpm():
    K = 200
    sch = D.DiffusionSchedule(K, beta_schedule="squaredcos_cap_v2")
    f = lambda t: np.cos((t + 0.008) / 1.008 * np.pi / 2) ** 2  # noqa: E731
    i = np.arange(K)
    betas = np.minimum(1 - f((i + 1) / K) / f(i / K), 0.999)
    np.testing.assert_allclose(sch.betas, betas, atol=1e-14)
    assert sch.betas[-1] == 0.999
    np.testing.assert_allclose(sch.alpha_bars, np.cumprod(1 - betas), rtol=1e-12)


@pytest.mark.parametrize("name", ["linear", "squaredcos_cap_v2"])
def test_common_frame_level_has_matching_snr(name):
    sch = D.DiffusionSchedule(1000, beta_schedule=name)
    lam = np.log(sch.alpha_bars / (1 - sch.alpha_bars))
    for s in [0.05, 0.2, 0.5, 0.77, 0.95]:
        level, ab, clamped = sch.level_for_time(s)
        assert not clamped
        assert math.sqrt(ab / (1 - ab)) == pytest.approx(s / (1 - s), rel=1e-9)
        # The continuous level interpolates the log-SNR linearly between integer levels.
        k = int(math.floor(level))
        f = level - k
        assert (1 - f) * lam[k] + f * lam[k + 1] == pytest.approx(2 * math.log(s / (1 - s)), abs=1e-9)
        assert sch.time_for_level(level) == pytest.approx(s, abs=1e-12)


def test_common_frame_clamps_outside_snr_range():
    sch = D.DiffusionSchedule(1000)
    s_min, s_max = sch.time_for_level(999), sch.time_for_level(0)
    assert 0 < s_min < 0.01 and 0.98 < s_max < 1
    for s in [0.0, s_min / 2]:
        assert sch.level_for_time(s) == (999.0, sch.alpha_bars[-1], True)
    for s in [1.0, (1 + s_max) / 2]:
        assert sch.level_for_time(s) == (0.0, sch.alpha_bars[0], True)
    assert sch.level_for_time(0.5)[2] is False


# ---------------------------------------------------------------------- textbook steps
def ddim_reference(ab, ab_prev, x, eps, eta, z):
    """Song et al. 2021, eq. 12 (with sigma from eq. 16)."""
    sigma = eta * np.sqrt((1 - ab_prev) / (1 - ab)) * np.sqrt(1 - ab / ab_prev)
    x0 = (x - np.sqrt(1 - ab) * eps) / np.sqrt(ab)
    return np.sqrt(ab_prev) * x0 + np.sqrt(1 - ab_prev - sigma ** 2) * eps + sigma * z


@pytest.mark.parametrize("name", ["linear", "squaredcos_cap_v2"])
@pytest.mark.parametrize("k,k_prev,eta", [(999, 899, 0.0), (500, 450, 0.3), (40, 39, 1.0), (99, -1, 0.0), (99, -1, 1.0)])
def test_ddim_step_equals_song_eq12(rng, name, k, k_prev, eta):
    sch = D.DiffusionSchedule(1000, beta_schedule=name)
    betas = np.linspace(1e-4, 0.02, 1000) if name == "linear" else sch.betas
    ab_all = np.cumprod(1 - betas)
    x, eps, z = rng.standard_normal((3, 4, 6))
    ab_prev = 1.0 if k_prev < 0 else ab_all[k_prev]
    ref = ddim_reference(ab_all[k], ab_prev, x, eps, eta, z)
    out = D.ddim_step(sch, x, eps, k=k, k_prev=k_prev, eta=eta, noise=z)
    np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-10)
    if eta == 0.0:
        np.testing.assert_allclose(D.ddim_step(sch, x, eps, k=k, k_prev=k_prev, eta=0.0), ref, rtol=1e-10, atol=1e-10)
    if k_prev == -1:  # final step: the clean estimate
        np.testing.assert_allclose(out, (x - np.sqrt(1 - ab_all[k]) * eps) / np.sqrt(ab_all[k]), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("k", [999, 500, 1, 0])
def test_ddpm_step_equals_ho_algorithm2(rng, k):
    """Ho et al. 2020 Algorithm 2: x_{t-1} = (x_t - beta_t/sqrt(1-ab_t) eps)/sqrt(alpha_t) + sigma_t z,
    sigma_t^2 = beta_tilde_t = (1-ab_{t-1})/(1-ab_t) beta_t ("fixed_small"), z = 0 at t = 0."""
    sch = D.DiffusionSchedule(1000)
    betas = np.linspace(1e-4, 0.02, 1000)
    ab = np.cumprod(1 - betas)
    x, eps, z = rng.standard_normal((3, 5, 3))
    ab_prev = ab[k - 1] if k > 0 else 1.0
    sigma = np.sqrt((1 - ab_prev) / (1 - ab[k]) * betas[k])
    ref = (x - betas[k] / np.sqrt(1 - ab[k]) * eps) / np.sqrt(1 - betas[k]) + sigma * z
    np.testing.assert_allclose(D.ddpm_step(sch, x, eps, k=k, noise=z), ref, rtol=1e-10, atol=1e-10)
    if k == 0:
        np.testing.assert_allclose(D.ddpm_step(sch, x, eps, k=0), ref, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(ref, (x - np.sqrt(1 - ab[0]) * eps) / np.sqrt(ab[0]), atol=1e-10)


def test_ddpm_posterior_strided_and_clipped(rng):
    """Posterior mean form (Ho et al. eq. 7) between arbitrary levels, optional x0 clipping."""
    sch = D.DiffusionSchedule(100, beta_schedule="squaredcos_cap_v2")
    ab = sch.alpha_bars
    x, eps, z = 3 * rng.standard_normal((3, 4, 2))
    k, kp = 60, 45
    alpha = ab[k] / ab[kp]
    beta = 1 - alpha
    for clip in (False, True):
        x0 = (x - np.sqrt(1 - ab[k]) * eps) / np.sqrt(ab[k])
        if clip:
            x0 = np.clip(x0, -1, 1)
        mean = np.sqrt(ab[kp]) * beta / (1 - ab[k]) * x0 + np.sqrt(alpha) * (1 - ab[kp]) / (1 - ab[k]) * x
        std = np.sqrt((1 - ab[kp]) / (1 - ab[k]) * beta)
        out = D.ddpm_step(sch, x, eps, k=k, noise=z, clip_sample=clip, k_prev=kp)
        np.testing.assert_allclose(out, mean + std * z, rtol=1e-10, atol=1e-10)
        assert D.ddpm_sigma(sch, k, kp) == pytest.approx(std, rel=1e-12)


def test_flow_euler_step(rng):
    x, v = rng.standard_normal((2, 3, 4))
    np.testing.assert_allclose(D.flow_euler_step(x, v, s=0.25, ds=0.25), x + 0.25 * v)
    with pytest.raises(ValueError, match="^ds"):
        D.flow_euler_step(x, v, s=0.9, ds=0.5)


# ---------------------------------------------------------------------- exact Gaussian sampling
N = 20000


def test_flow_euler_recovers_gaussian():
    # 200 Euler steps: the deterministic covariance bias is 0.007 (exact affine propagation), inside the allowance.
    r = D.sample_flow(D.GaussianField(M2, S2), 200, batch_size=N, seed=1)
    assert (r.steps, r.field_evaluations) == (200, 200) and r.wall_time_us > 0
    moments_ok(r.samples, M2, S2, "flow euler")


@pytest.mark.parametrize("name", ["linear", "squaredcos_cap_v2"])
def test_ddim_eta0_recovers_gaussian(name):
    sch = D.DiffusionSchedule(1000, beta_schedule=name)
    # 300 DDIM steps: deterministic covariance bias <= 0.007, mean bias < 0.002.
    for field in (D.GaussianEpsilonField(M2, S2, sch), D.GaussianField(M2, S2)):
        r = D.sample_ddim(field, sch, 300, eta=0.0, batch_size=N, seed=2)
        assert r.steps == 300
        moments_ok(r.samples, M2, S2, f"ddim {name} {type(field).__name__}")


def test_ddpm_and_stochastic_ddim_recover_gaussian():
    sch = D.DiffusionSchedule(1000)
    eps_field = D.GaussianEpsilonField(M2, S2, sch)
    moments_ok(D.sample_ddpm(eps_field, sch, batch_size=N, seed=3).samples, M2, S2, "ddpm 1000")
    moments_ok(D.sample_ddim(eps_field, sch, 300, eta=1.0, batch_size=N, seed=4).samples, M2, S2, "ddim eta=1")


def test_gaussian_mixture_field_recovers_mixture():
    w = np.array([0.3, 0.7])
    means = np.array([[-1.0, 0.0], [1.0, 0.5]])
    covs = np.array([np.eye(2) * 0.05, np.array([[0.1, 0.02], [0.02, 0.08]])])
    r = D.sample_flow(D.GaussianMixtureField(w, means, covs), 200, batch_size=N, seed=5)
    frac = np.mean(r.samples[:, 0] < 0)
    assert abs(frac - 0.3) < 5 * math.sqrt(0.21 / N) + 0.005
    mean = w @ means
    cov = sum(wi * (ci + np.outer(mi - mean, mi - mean)) for wi, mi, ci in zip(w, means, covs))
    moments_ok(r.samples, mean, cov, "mixture")


# ---------------------------------------------------------------------- Python-implemented fields
def test_python_field_inside_cpp_sampler_matches_cpp_field():
    py_field = NumpyGaussianField(M2, S2)
    x0 = D.standard_normal(64, 2, seed=7)
    a = D.sample_flow(py_field, 20, x0=x0)
    b = D.sample_flow(D.GaussianField(M2, S2), 20, x0=x0)
    np.testing.assert_allclose(a.samples, b.samples, atol=1e-10)
    assert py_field.calls == 20 and a.field_evaluations == 20
    sch = D.DiffusionSchedule(100)
    np.testing.assert_allclose(D.sample_ddim(py_field, sch, 10, x0=x0).samples,
                               D.sample_ddim(D.GaussianField(M2, S2), sch, 10, x0=x0).samples, atol=1e-10)


def test_python_diffusion_field_recovers_gaussian():
    moments_ok(D.sample_flow(NumpyGaussianEpsField(M2, S2), 200, batch_size=N, seed=8).samples, M2, S2, "py eps")


class ArmFailure(RuntimeError):
    pass


def test_python_field_exception_propagates_unchanged():
    class Raising(NumpyGaussianField):
        def evaluate(self, x, s, cond, use_condition):
            if s > 0.3:
                raise ArmFailure(f"failed at s={s}")
            return super().evaluate(x, s, cond, use_condition)

    sch = D.DiffusionSchedule(100)
    for run in (lambda f: D.sample_flow(f, 10, batch_size=2), lambda f: D.sample_ddim(f, sch, 10, batch_size=2),
                lambda f: D.sample_ddpm(f, sch, batch_size=2)):
        with pytest.raises(ArmFailure, match="failed at s="):
            run(Raising(M2, S2))


def test_python_field_bad_outputs_raise_value_error():
    class BadShape(NumpyGaussianField):
        def evaluate(self, x, s, cond, use_condition):
            x1, e, v = super().evaluate(x, s, cond, use_condition)
            return x1, e, v[:, :1]

    class NotATuple(NumpyGaussianField):
        def evaluate(self, x, s, cond, use_condition):
            return 3.0

    class NanOut(NumpyGaussianField):
        def evaluate(self, x, s, cond, use_condition):
            x1, e, v = super().evaluate(x, s, cond, use_condition)
            return x1, e, v * np.nan

    with pytest.raises(ValueError, match=r"\(v\): expected shape \(4, 2\), got \(4, 1\)"):
        D.sample_flow(BadShape(M2, S2), 3, batch_size=4)
    with pytest.raises(ValueError, match="x1_hat, eps_hat, v"):
        D.sample_flow(NotATuple(M2, S2), 3, batch_size=4)
    with pytest.raises(ValueError, match="finite"):
        D.sample_flow(NanOut(M2, S2), 3, batch_size=4)
    with pytest.raises(ValueError, match="^field"):
        D.sample_flow(object(), 3)


def test_torch_module_as_python_field():
    torch = pytest.importorskip("torch")
    spec = nn.make_denoiser_spec(3, cond_dim=2, hidden=16, depth=3, time_embed_dim=8)
    weights = nn.init_weights(spec, seed=4)
    tnet = nn.torch_network(spec, weights)

    class TorchFlowField:
        dim, cond_dim = 3, 2

        def evaluate(self, x, s, cond, use_condition):
            c = cond if use_condition else np.zeros((x.shape[0], 2))
            with torch.no_grad():
                v = tnet(torch.from_numpy(x).float(), torch.full((x.shape[0],), float(s)),
                         torch.from_numpy(c).float()).double().numpy()
            return x + (1 - s) * v, x - s * v, v

    cond = np.tile([0.3, -0.2], (5, 1))
    a = D.sample_flow(TorchFlowField(), 4, cond=cond, seed=3)
    b = D.sample_flow(D.FlowPolicy(nn.Network(spec, weights)), 4, cond=cond, seed=3)
    np.testing.assert_allclose(a.samples, b.samples, atol=1e-4)


# ---------------------------------------------------------------------- policies
def make_network(dim=4, cond_dim=3, seed=0):
    spec = nn.make_denoiser_spec(dim, cond_dim=cond_dim, hidden=32, depth=3, time_embed_dim=8)
    return nn.Network(spec, nn.init_weights(spec, seed=seed))


def test_flow_policy_is_network_velocity(rng):
    net = make_network()
    p = D.FlowPolicy(net)
    assert (p.dim, p.cond_dim) == (4, 3) and p.network is net
    x, cond = rng.standard_normal((5, 4)), rng.standard_normal((5, 3))
    x1, eps, v = p.evaluate(x, 0.4, cond)
    np.testing.assert_allclose(v, net.forward(x, np.full(5, 0.4), cond), atol=1e-5)
    np.testing.assert_allclose(x1, x + 0.6 * v, atol=1e-12)
    np.testing.assert_allclose(eps, x - 0.4 * v, atol=1e-12)
    # Condition dropped = zero condition vector.
    np.testing.assert_allclose(p.evaluate(x, 0.4, use_condition=False)[2],
                               net.forward(x, np.full(5, 0.4), np.zeros((5, 3))), atol=1e-5)
    # A 1-D condition is broadcast.
    np.testing.assert_allclose(p.evaluate(x, 0.4, cond[0])[2], net.forward(x, np.full(5, 0.4), np.tile(cond[0], (5, 1))),
                               atol=1e-5)
    # So is a one-row condition; any other row count is an error naming `cond`.
    np.testing.assert_array_equal(p.evaluate(x, 0.4, cond[:1])[2], p.evaluate(x, 0.4, cond[0])[2])
    with pytest.raises(ValueError, match="cond"):
        p.evaluate(x, 0.4, cond[:2])


def test_diffusion_policy_common_frame(rng):
    net = make_network(seed=1)
    sch = D.DiffusionSchedule(1000, beta_schedule="squaredcos_cap_v2")
    p = D.DiffusionPolicy(net, sch)
    x, cond = rng.standard_normal((5, 4)), rng.standard_normal((5, 3))
    for s in (0.1, 0.5, 0.9):
        level, ab, _ = sch.level_for_time(s)
        eps_net = net.forward(x * math.sqrt(ab) / s, np.full(5, level), cond)
        x1, eps, v = p.evaluate(x, s, cond)
        np.testing.assert_allclose(eps, eps_net, atol=1e-4)
        np.testing.assert_allclose(x1, (x - (1 - s) * eps_net) / s, atol=1e-3)
        np.testing.assert_allclose(v, (x - eps_net) / s, atol=1e-3)
    for s in (0.0, 1.0):
        assert all(np.all(np.isfinite(a)) for a in p.evaluate(x, s, cond))
    with pytest.raises(ValueError, match="^network"):
        D.FlowPolicy("not a network")
    with pytest.raises(ValueError, match="^schedule"):
        D.DiffusionPolicy(net, 100)


def test_diffusion_policy_in_every_sampler(rng):
    p = D.DiffusionPolicy(make_network(seed=2), D.DiffusionSchedule(100))
    cond = rng.standard_normal((3, 3))
    for r in (D.sample_flow(p, 5, cond=cond), D.sample_ddim(p, p.schedule, 5, cond=cond, eta=0.5),
              D.sample_ddpm(p, p.schedule, 10, cond=cond)):
        assert r.samples.shape == (3, 4) and np.all(np.isfinite(r.samples))


# ---------------------------------------------------------------------- determinism and trajectories
def test_same_seed_same_samples():
    sch = D.DiffusionSchedule(100)
    f = D.GaussianEpsilonField(M2, S2, sch)
    for run in (lambda seed: D.sample_flow(f, 10, batch_size=16, seed=seed),
                lambda seed: D.sample_ddim(f, sch, 10, eta=1.0, batch_size=16, seed=seed),
                lambda seed: D.sample_ddpm(f, sch, batch_size=16, seed=seed)):
        a, b, c = run(11).samples, run(11).samples, run(12).samples
        np.testing.assert_array_equal(a, b)
        assert np.abs(a - c).max() > 1e-3
    x0 = D.standard_normal(16, 2, seed=11)
    np.testing.assert_array_equal(D.sample_flow(f, 10, x0=x0).samples, D.sample_flow(f, 10, batch_size=16, seed=11).samples)
    # DDIM with eta = 0 depends on x0 only; the step-noise stream is independent of x0's.
    np.testing.assert_array_equal(D.sample_ddim(f, sch, 10, x0=x0, seed=1).samples, D.sample_ddim(f, sch, 10, x0=x0, seed=2).samples)


def test_trajectory_for_overlays():
    sch = D.DiffusionSchedule(100)
    f = D.GaussianField(M2, S2)
    r = D.sample_flow(f, 8, batch_size=3, return_trajectory=True)
    assert len(r.trajectory) == 9 and r.trajectory[-1].shape == (3, 2)
    np.testing.assert_allclose(r.trajectory_times, np.arange(9) / 8)
    np.testing.assert_array_equal(r.trajectory[-1], r.samples)
    r = D.sample_ddim(f, sch, 5, batch_size=3, return_trajectory=True)
    assert len(r.trajectory) == 6 and np.all(np.diff(r.trajectory_times) > 0) and r.trajectory_times[-1] == 1.0
    assert D.sample_flow(f, 2, batch_size=3).trajectory is None


def test_timestep_spacing():
    assert D.vp_timesteps(1000, 5) == [999, 799, 599, 399, 199]
    assert D.vp_timesteps(1000, 5, "leading") == [800, 600, 400, 200, 0]
    sch = D.DiffusionSchedule(1000)
    f = D.GaussianField(M2, S2)
    a = D.sample_ddim(f, sch, 5, batch_size=4, timestep_spacing="leading").samples
    b = D.sample_ddim(f, sch, 5, batch_size=4, timestep_spacing="trailing").samples
    assert np.abs(a - b).max() > 1e-6


# ---------------------------------------------------------------------- validation
def test_bad_inputs_raise_value_error_naming_the_argument():
    sch = D.DiffusionSchedule(100)
    g = D.GaussianField(M2, S2)
    p = D.FlowPolicy(make_network())
    x = np.zeros((2, 2))
    cases = [
        ("num_train_steps", lambda: D.DiffusionSchedule(0)),
        ("num_train_steps", lambda: D.DiffusionSchedule(2.5)),
        ("beta_schedule", lambda: D.DiffusionSchedule(10, beta_schedule="cosine")),
        ("beta_start", lambda: D.DiffusionSchedule(10, beta_start=-0.1)),
        ("mean", lambda: D.GaussianField([[0.0, 1.0]], S2)),
        ("cov", lambda: D.GaussianField(M2, np.eye(3))),
        ("cov", lambda: D.GaussianField(M2, -np.eye(2))),
        ("cov", lambda: D.GaussianField(M2, np.array([[1.0, np.nan], [np.nan, 1.0]]))),
        ("x", lambda: g.evaluate(np.zeros((2, 3)), 0.5)),
        ("x", lambda: g.evaluate(np.zeros((2, 2), dtype=np.int64), 0.5)),
        ("x", lambda: g.evaluate(np.full((2, 2), np.nan), 0.5)),
        ("s", lambda: g.evaluate(x, 1.5)),
        ("cond", lambda: p.evaluate(np.zeros((2, 4)), 0.5)),
        ("cond", lambda: p.evaluate(np.zeros((2, 4)), 0.5, np.zeros((2, 2)))),
        ("num_steps", lambda: D.sample_flow(g, -3)),
        ("num_steps", lambda: D.sample_flow(g, 0)),
        ("num_steps", lambda: D.sample_flow(g, 2.0)),
        ("num_steps", lambda: D.sample_ddim(g, sch, 101)),
        ("num_steps", lambda: D.sample_ddpm(g, sch, 0)),
        ("x0", lambda: D.sample_flow(g, 3, x0=np.zeros((4, 3)))),
        ("x0", lambda: D.sample_flow(g, 3, x0=np.zeros((4, 2), dtype=np.int32))),
        ("x0", lambda: D.sample_flow(g, 3, x0=np.array([[0.0, np.inf]]))),
        ("cond", lambda: D.sample_flow(p, 3, batch_size=2)),
        ("cond", lambda: D.sample_flow(p, 3, cond=np.zeros((2, 3), dtype=bool))),
        ("cond", lambda: D.sample_flow(p, 3, cond=np.full((2, 3), np.nan))),
        ("eta", lambda: D.sample_ddim(g, sch, 5, eta=-0.5)),
        ("eta", lambda: D.ddim_step(sch, x, x, k=10, k_prev=5, eta=-1.0)),
        ("timestep_spacing", lambda: D.sample_ddim(g, sch, 5, timestep_spacing="linspace")),
        ("seed", lambda: D.sample_flow(g, 3, seed=-1)),
        ("batch_size", lambda: D.sample_flow(g, 3, batch_size=0)),
        ("k", lambda: D.ddim_step(sch, x, x, k=100, k_prev=5)),
        ("k", lambda: D.ddpm_step(sch, x, x, k=-1)),
        ("k_prev", lambda: D.ddim_step(sch, x, x, k=10, k_prev=10)),
        ("k_prev", lambda: D.ddim_step(sch, x, x, k=10, k_prev=-2)),
        ("noise", lambda: D.ddpm_step(sch, x, x, k=10)),
        ("noise", lambda: D.ddim_step(sch, x, x, k=10, k_prev=5, eta=0.5)),
        ("noise", lambda: D.ddim_step(sch, x, x, k=10, k_prev=5, eta=0.5, noise=np.zeros((2, 3)))),
        ("eps", lambda: D.ddim_step(sch, x, np.zeros((3, 2)), k=10, k_prev=5)),
        ("x_t", lambda: D.ddpm_step(sch, np.zeros(2), x, k=3)),
        ("schedule", lambda: D.sample_ddim(g, "linear", 5)),
        ("weights", lambda: D.GaussianMixtureField([-1.0], [[0.0, 0.0]], [np.eye(2)])),
        ("covs", lambda: D.GaussianMixtureField([1.0], [[0.0, 0.0]], np.eye(2))),
    ]
    for name, fn in cases:
        with pytest.raises(ValueError) as info:
            fn()
        assert str(info.value).startswith(name), f"{name}: got {info.value!r}"


# ---------------------------------------------------------------------- threads and the GIL
def test_cpp_sampler_releases_the_gil_and_fields_are_thread_safe():
    import threading
    import time

    g = D.GaussianField(M2, S2)
    x0 = D.standard_normal(4000, 2, seed=1)

    def spin(alive):
        """Loop until alive() is False (checked every 256 iterations); returns the iterations."""
        n = 0
        while True:
            for _ in range(256):
                n += 1
            if not alive():
                return n

    end = time.perf_counter() + 0.1
    rate = spin(lambda: time.perf_counter() < end) / 0.1  # iterations per second, main thread alone
    results = {}
    worker = threading.Thread(target=lambda: results.update(long=D.sample_flow(g, 2000, x0=x0).samples))
    t0 = time.perf_counter()
    worker.start()
    ticks = spin(worker.is_alive)
    elapsed = time.perf_counter() - t0
    worker.join()
    assert elapsed > 0.05
    # Holding the GIL for the C++ run would leave this loop only the moments around the call.
    assert ticks > 0.1 * rate * elapsed, (ticks, rate, elapsed)
    assert results["long"].shape == (4000, 2)

    # Shared instances (per-instance mutex on scratch buffers): identical results from 4 threads.
    p = D.FlowPolicy(make_network())
    cond = np.full((1, 3), 0.2)
    x1 = D.standard_normal(1, 4, seed=2)
    expected = D.sample_flow(p, 50, x0=x1, cond=cond).samples
    out = []
    threads = [threading.Thread(target=lambda: out.append(D.sample_flow(p, 50, x0=x1, cond=cond).samples))
               for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(out) == 4
    for o in out:
        np.testing.assert_array_equal(o, expected)


def test_flow_midpoint_is_second_order():
    """On an exact Gaussian-mixture field (curved flow), halving the step cuts the midpoint error
    about 4x (Euler: about 2x); 2 field evaluations per step; matches a 2000-step Euler reference."""
    field = D.GaussianMixtureField([0.5, 0.5], [[-1.5, 0.5], [1.5, -0.5]], [np.eye(2) * 0.05, np.eye(2) * 0.05])
    x0 = D.standard_normal(256, 2, 7)
    ref = D.sample_flow(field, 2000, x0=x0).samples
    err = lambda r: float(np.abs(np.asarray(r.samples) - ref).max())
    mid = [D.sample_flow_midpoint(field, n, x0=x0) for n in (20, 40)]
    eul = [D.sample_flow(field, n, x0=x0) for n in (20, 40)]
    assert (mid[0].steps, mid[0].field_evaluations) == (20, 40)
    assert err(mid[0]) / err(mid[1]) > 3.0
    assert err(eul[0]) / err(eul[1]) < 2.5
    assert err(mid[1]) < err(eul[1])
    traj = D.sample_flow_midpoint(field, 4, x0=x0[:2], return_trajectory=True)
    assert len(traj.trajectory) == 5
    with pytest.raises(ValueError, match="num_steps"):
        D.sample_flow_midpoint(field, 0, x0=x0)
