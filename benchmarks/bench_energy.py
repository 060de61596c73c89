"""Energy timings: E_coord value+gradient, composed+guided sampling, energy-aware samplers, landscapes.

Figures (best of `repeat`, wall clock from Python, so they include the binding overhead):
1. us per candidate for E_coord value + gradient (batch of 256), joint_space and link_distance
   modes; baselines in the same run: the same gradient by central finite differences of the C++
   value (32 extra evaluations, what docs/design.md §4 rules out) and, for the position terms 0..4 alone,
   a vectorised NumPy implementation.
2. us per bimanual action (batch 1 and per row of batch 64) with 5 flow-Euler steps of a
   composition of 5 networks per step (bimanual prior, left/right conditional and unconditional;
   MLPs of width 256, depth 4): plain composition (baseline), guided, Algorithm 1 and Algorithm 2
   (thresholds calibrated at the 50th/90th percentiles).
3. Time of a 200x200 landscape of E_total (E_comp with those networks + E_coord with IK),
   baseline: per-point TotalEnergy.evaluate from Python on a subsample, extrapolated.
Run: python3 benchmarks/bench_energy.py (installed package; EA_BENCH_DEV=1 for the development tree and its
build/dev core; BENCH_QUICK=1 for a seconds-long smoke run, see benchmarks/_bench.py)
"""
import time

import numpy as np

import _bench  # noqa: F401  (selects the installed package or the development tree)
import energyaction.denoise as dn
from energyaction import action, compose, energy, kinematics, nn

DOWN = [1.0, 0.0, 0.0, 0.0]


def best_time(fn, repeat=3):
    repeat = 1 if _bench.QUICK else repeat
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def numpy_position_terms(a, h, sync_eps=0.01, d_ee=0.15):
    """Terms 0..4 and their gradient w.r.t. the 16-D action (vectorised NumPy baseline)."""
    p = np.stack([a[:, 0:3], a[:, 8:11]], axis=1)                       # B, 2, 3
    ph = [np.stack([h[:, 16 * k:16 * k + 3], h[:, 16 * k + 8:16 * k + 11]], axis=1) for k in range(3)]
    dv, da, dj = p - ph[2], p - 2 * ph[2] + ph[1], p - 3 * ph[2] + 3 * ph[1] - ph[0]
    n = np.sqrt(np.sum(dv ** 2, axis=2) + sync_eps ** 2)                # B, 2
    u = dv / n[..., None]
    du = u[:, 0] - u[:, 1]
    sync = (n[:, 0] - n[:, 1]) ** 2 + np.sum(du ** 2, axis=1)
    delta = p[:, 0] - p[:, 1]
    d = np.sqrt(np.sum(delta ** 2, axis=1) + 1e-18)
    hinge = np.maximum(0.0, d_ee - d)
    terms = np.stack([np.sum(dv ** 2, (1, 2)), np.sum(da ** 2, (1, 2)), np.sum(dj ** 2, (1, 2)), sync, hinge ** 2], 1)
    g = np.zeros((a.shape[0], 5, 2, 3))
    g[:, 0], g[:, 1], g[:, 2] = 2 * dv, 2 * da, 2 * dj

    def proj(ui, ni, v):
        return (v - ui * np.sum(ui * v, axis=1, keepdims=True)) / ni[:, None]

    g[:, 3, 0] = 2 * (n[:, 0] - n[:, 1])[:, None] * u[:, 0] + 2 * proj(u[:, 0], n[:, 0], du)
    g[:, 3, 1] = -2 * (n[:, 0] - n[:, 1])[:, None] * u[:, 1] - 2 * proj(u[:, 1], n[:, 1], du)
    ge = -2 * hinge[:, None] * delta / d[:, None]
    g[:, 4, 0], g[:, 4, 1] = ge, -ge
    grad = np.zeros((a.shape[0], 5, 16))
    grad[:, :, 0:3], grad[:, :, 8:11] = g[:, :, 0], g[:, :, 1]
    return terms, grad


def candidates(rng, B):
    """Bimanual candidates near the middle of the table, arms 5-25 cm apart, with histories."""
    a = np.zeros((B, 16))
    a[:, 0:3] = rng.uniform([0.4, 0.02, 0.2], [0.6, 0.12, 0.4], (B, 3))
    a[:, 8:11] = rng.uniform([0.4, -0.12, 0.2], [0.6, -0.02, 0.4], (B, 3))
    a[:, 3:7] = a[:, 11:15] = DOWN
    a[:, 7] = a[:, 15] = 1.0
    h = np.tile(a, 3) + rng.normal(0, 0.03, (B, 48))
    return a, h


def bench_coordination(rng, B=256):
    a, h = candidates(rng, B)
    left, right = kinematics.panda("left"), kinematics.panda("right")
    home = np.concatenate([kinematics.HOME_Q, kinematics.HOME_Q])
    print(f"== E_coord value + gradient, batch {B} (us per candidate)")
    for mode in ("joint_space", "link_distance"):
        E = energy.CoordinationEnergy(energy.CoordinationParams(joint_mode=mode), left_chain=left, right_chain=right)
        # warm start at the solution of a nearby pose, as at inference (current joints)
        j = E.evaluate(a + rng.normal(0, 0.01, a.shape), h, home, gradient="none").joints
        core = E._c
        t_ours = best_time(lambda: core.evaluate(a, h, j, "total")) / B
        t_value = best_time(lambda: core.evaluate(a, h, j, "none")) / B

        def finite_differences():
            core.evaluate(a, h, j, "none")
            for k in range(16):
                e = np.zeros(16)
                e[k] = 1e-6
                core.evaluate(a + e, h, j, "none")
                core.evaluate(a - e, h, j, "none")

        t_fd = best_time(finite_differences, repeat=1) / B
        print(f"  {mode:14s} analytic {t_ours * 1e6:8.1f} us   value only {t_value * 1e6:8.1f} us   "
              f"central FD {t_fd * 1e6:9.1f} us   FD / analytic = {t_fd / t_ours:6.1f}x")
    # NumPy baseline of the IK-free terms 0..4 only (the C++ figures above include two IKs per candidate)
    t_np = best_time(lambda: numpy_position_terms(a, h)) / B
    terms_np, grad_np = numpy_position_terms(a, h)
    r = energy.CoordinationEnergy().evaluate(a, h, home, gradient="per_term")
    err = max(np.max(np.abs(terms_np - r.terms[:, :5])), np.max(np.abs(grad_np - r.term_grads[:, :5])))
    print(f"  numpy terms 0-4 + gradient: {t_np * 1e6:.2f} us per candidate (max |diff| vs C++ {err:.1e})")


def make_policies(seed=0, hidden=256, depth=4, cond_dim=16):
    def flow(dim, c):
        spec = nn.make_denoiser_spec(dim, c, hidden=hidden, depth=depth, time_embed_dim=32, time_scale=100.0)
        return dn.FlowPolicy(nn.Network(spec, nn.init_weights(spec, seed=seed + dim + c)))

    left, right = flow(10, cond_dim), flow(10, cond_dim)
    prior = flow(20, 0)
    return left, right, compose.ComposedField(left, right, prior=prior, w_left=1.0, w_right=1.0)


def per_action(fn, B, repeat=5):
    return best_time(fn, repeat) / B * 1e6


def bench_sampling(rng):
    left, right, comp = make_policies()
    prior = comp.prior
    codec = action.BimanualCodec()
    coord = energy.CoordinationEnergy()
    total = energy.TotalEnergy(energy.CompositionalEnergy(left, right), coord, codec)
    # each variant over a composed field of its own: the helper's back-off state is per composed
    # field, so one variant's unhelpful hand-offs do not switch off the next one's helper
    guided = energy.GuidedField(compose.ComposedField(left, right, prior=prior), coord, codec)
    # same-run baseline: the IK on the caller
    guided_serial_ik = energy.GuidedField(compose.ComposedField(left, right, prior=prior), coord, codec, split_ik=False)
    home = np.concatenate([kinematics.HOME_Q, kinematics.HOME_Q])
    print("== composed (+guided) action, 5 flow steps, 5 networks (256 x 4) per step (us per action)")
    # thresholds from 64 observations (50th / 90th percentile of the initial-step energy)
    a_cal, h_cal = candidates(rng, 64)
    c_cal = rng.normal(size=(64, 32))
    cal = energy.calibrate_thresholds(comp, total, c_cal, energy.guided_condition(c_cal, h_cal, home))
    print(f"  calibrated tau_low {cal.tau_low:.3f}, tau_high {cal.tau_high:.3f}")
    for B in ((1, 4) if _bench.QUICK else (1, 64)):
        a, h = candidates(rng, B)
        c = rng.normal(size=(B, 32))
        cond = energy.guided_condition(c, h, home)
        x0 = dn.standard_normal(B, 20, 1)
        t_plain = per_action(lambda: dn.sample_flow(comp, 5, x0=x0, cond=c), B)
        t_guided_serial = per_action(lambda: dn.sample_flow(guided_serial_ik, 5, x0=x0, cond=cond), B)
        t_guided = per_action(lambda: dn.sample_flow(guided, 5, x0=x0, cond=cond), B)
        assert np.array_equal(dn.sample_flow(guided, 5, x0=x0, cond=cond).samples,
                              dn.sample_flow(guided_serial_ik, 5, x0=x0, cond=cond).samples)
        r1 = energy.sample_adaptive(guided, total, cond=cond, x0=x0, tau_low=cal.tau_low, tau_high=cal.tau_high)
        t_a1 = per_action(lambda: energy.sample_adaptive(guided, total, cond=cond, x0=x0, tau_low=cal.tau_low,
                                                     tau_high=cal.tau_high), B)
        r2 = energy.sample_early_stop(guided, total, cond=cond, x0=x0, tau_low=cal.tau_low)
        t_a2 = per_action(lambda: energy.sample_early_stop(guided, total, cond=cond, x0=x0, tau_low=cal.tau_low), B)
        print(f"  batch {B:3d}: plain {t_plain:9.1f}   guided {t_guided:9.1f} ({t_guided / t_plain:4.2f}x plain; "
              f"IK on the caller {t_guided_serial:9.1f}, split {t_guided_serial / t_guided:4.2f}x faster)   "
              f"Alg.1 {t_a1:9.1f} (mean steps {r1.mean_steps:.2f})   Alg.2 {t_a2:9.1f} (mean steps {r2.mean_steps:.2f})")
    return left, right, total, coord


def bench_landscape(rng, total, n=200):
    a, h = candidates(rng, 1)
    home = np.concatenate([kinematics.HOME_Q, kinematics.HOME_Q])
    cond = energy.guided_condition(rng.normal(size=(1, 32)), h, home)[0]
    v0 = np.linspace(0.0, 0.25, n)
    v1 = np.linspace(-0.25, 0.0, n)
    t_grid = best_time(lambda: energy.landscape(total, a[0], cond, "left.y", v0, "right.y", v1), repeat=1)
    sub = 200
    pts = np.tile(a[0], (sub, 1))
    pts[:, 1] = rng.choice(v0, sub)
    pts[:, 9] = rng.choice(v1, sub)
    x = total.codec.encode(pts)
    t0 = time.perf_counter()
    for k in range(sub):
        total.evaluate(x[k:k + 1], cond)
    t_loop = (time.perf_counter() - t0) / sub * n * n
    print(f"== {n}x{n} landscape of E_total (E_comp 2 probes x 2 arms + E_coord with IK): {t_grid:.2f} s "
          f"({t_grid / (n * n) * 1e6:.1f} us per point); per-point Python loop (extrapolated) {t_loop:.2f} s, "
          f"ratio {t_loop / t_grid:.1f}x")


def main():
    print(_bench.describe())
    rng = np.random.default_rng(0)
    bench_coordination(rng, B=8 if _bench.QUICK else 256)
    _, _, total, _ = bench_sampling(rng)
    bench_landscape(rng, total, n=10 if _bench.QUICK else 200)


if __name__ == "__main__":
    main()
