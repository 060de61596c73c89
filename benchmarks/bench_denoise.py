"""Composed bimanual action: C++ core vs PyTorch eager, same weights, same run.

Computation (one action): 5 flow-matching Euler steps, batch 1, of the composed field (DESIGN §3)
    v = v_bi(x | none) + (v_L(x_L | c_L) - v_L(x_L | none)) + (v_R(x_R | c_R) - v_R(x_R | none)),
i.e. 5 field (MLP) evaluations per step, 25 per action, over three networks: left arm, right arm
(condition dropped = zero condition, as in classifier-free guidance) and the bimanual prior.

Networks, built with ``energyaction.nn.make_denoiser_spec`` (exact spec printed at start):
    arm:   x (10) ++ sinusoidal temb(t) (32, time_scale 1, max_period 1e4, freq_shift 1) ++ cond (64)
           -> linear 256 -> mish -> linear 256 -> mish -> linear 256 -> mish -> linear 10
    prior: x (20) ++ temb(t) (32) -> the same 256-wide trunk -> linear 20
(width 256, depth 4 = four linear layers), float32, PyTorch-default initialisation (seeded).

Baseline: a hand-written PyTorch eager implementation of the identical computation (F.linear,
F.mish, torch.cat; no per-layer interpreter) with the same weights, under torch.inference_mode,
torch.set_num_threads(1) (the C++ core is single-threaded); its samples are checked against the
C++ ones. A second PyTorch variant batches each arm's conditional and unconditional rows into one
forward call (3 network calls per step instead of 5), as CFG implementations often do.

Run: ``python benchmarks/bench_denoise.py`` (installed package, or ENERGYACTION_CORE_DIR +
PYTHONPATH=python for a development build). Prints µs/action for each, the ratios, and batch-256
throughput. Goals (2-core dev machine):
>= 10x faster than PyTorch eager and <= 200 µs per action.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

from energyaction import _core, nn
from energyaction import denoise as D
from energyaction.compose import ComposedField

ARM_DIM, ARM_COND, PRIOR_DIM = 10, 64, 20
HIDDEN, DEPTH, TEMB = 256, 4, 32
STEPS = 5


def build():
    arm_spec = nn.make_denoiser_spec(ARM_DIM, cond_dim=ARM_COND, hidden=HIDDEN, depth=DEPTH, time_embed_dim=TEMB,
                                     activation="mish")
    prior_spec = nn.make_denoiser_spec(PRIOR_DIM, cond_dim=0, hidden=HIDDEN, depth=DEPTH, time_embed_dim=TEMB,
                                       activation="mish")
    nets = {
        "left": nn.Network(arm_spec, nn.init_weights(arm_spec, seed=1)),
        "right": nn.Network(arm_spec, nn.init_weights(arm_spec, seed=2)),
        "prior": nn.Network(prior_spec, nn.init_weights(prior_spec, seed=3)),
    }
    return arm_spec, prior_spec, nets


class TorchComposed:
    """PyTorch eager twin of ComposedField(FlowPolicy(left), FlowPolicy(right), FlowPolicy(prior)) + Euler."""

    def __init__(self, nets, torch):
        self.torch = torch
        self.F = torch.nn.functional
        self.params = {}
        for name, net in nets.items():
            w = {k: torch.from_numpy(np.array(v)) for k, v in net.weights.items()}
            layers = [(w[f"fc{i}.weight"], w[f"fc{i}.bias"]) for i in range(DEPTH - 1)]
            layers.append((w["out.weight"], w["out.bias"]))
            self.params[name] = layers
        temb = next(L for L in nets["left"].spec if L["type"] == "time_embedding")
        h = temb["dim"] // 2
        k = np.arange(h, dtype=np.float64)
        f = float(temb["time_scale"]) * np.exp(-math.log(float(temb["max_period"])) * k / (h - float(temb["freq_shift"])))
        self.freqs = torch.from_numpy(f.astype(np.float32))

    def mlp(self, name, x, t, cond=None):
        torch, F = self.torch, self.F
        arg = t[:, None] * self.freqs
        parts = [x, torch.sin(arg), torch.cos(arg)] + ([cond] if cond is not None else [])
        h = torch.cat(parts, dim=1)
        layers = self.params[name]
        for wgt, b in layers[:-1]:
            h = F.mish(F.linear(h, wgt, b))
        return F.linear(h, *layers[-1])

    def sample(self, x0, cond, batched_cfg=False):
        torch = self.torch
        x = x0.clone()
        B = x.shape[0]
        c_l, c_r = cond[:, :ARM_COND], cond[:, ARM_COND:]
        zero = torch.zeros_like(c_l)
        for i in range(STEPS):
            t = torch.full((B,), i / STEPS)
            x_l, x_r = x[:, :ARM_DIM], x[:, ARM_DIM:]
            v = self.mlp("prior", x, t)
            if batched_cfg:
                t2 = torch.cat([t, t])
                o_l = self.mlp("left", torch.cat([x_l, x_l]), t2, torch.cat([c_l, zero]))
                o_r = self.mlp("right", torch.cat([x_r, x_r]), t2, torch.cat([c_r, zero]))
                d = torch.cat([o_l[:B] - o_l[B:], o_r[:B] - o_r[B:]], dim=1)
            else:
                d = torch.cat([self.mlp("left", x_l, t, c_l) - self.mlp("left", x_l, t, zero),
                               self.mlp("right", x_r, t, c_r) - self.mlp("right", x_r, t, zero)], dim=1)
            x = x + (v + d) / STEPS
        return x


def time_per_call(fn, calls, repeats):
    """Median wall time of one call (µs) over calls * repeats individually timed calls (robust to
    preemption on a shared machine)."""
    fn()
    samples = []
    clock = time.perf_counter_ns
    for _ in range(calls * repeats):
        t0 = clock()
        fn()
        samples.append((clock() - t0) / 1e3)
    return statistics.median(samples)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--calls", type=int, default=200, help="calls per timing repeat (batch 1)")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    arm_spec, prior_spec, nets = build()
    print("arm spec:  ", " -> ".join(f"{L['type']}" + (f"[{L['out_features']}]" if L["type"] == "linear" else "")
                                    for L in arm_spec if L["type"] not in ("input",)))
    print(f"arm: x {ARM_DIM} + temb {TEMB} + cond {ARM_COND} -> {HIDDEN} x{DEPTH - 1} (mish) -> {ARM_DIM}; "
          f"{nets['left'].num_parameters} params. prior: x {PRIOR_DIM} + temb {TEMB} -> {HIDDEN} x{DEPTH - 1} -> "
          f"{PRIOR_DIM}; {nets['prior'].num_parameters} params")
    left, right, prior = (D.FlowPolicy(nets[k]) for k in ("left", "right", "prior"))
    field = ComposedField(left, right, prior)
    tc = TorchComposed(nets, torch)

    rng = np.random.default_rng(0)
    x0 = rng.standard_normal((1, PRIOR_DIM))
    cond = rng.standard_normal((1, 2 * ARM_COND))
    x0_t, cond_t = torch.from_numpy(x0).float(), torch.from_numpy(cond).float()

    # Same computation: C++ and PyTorch samples agree (float32 rounding only).
    ref = D.sample_flow(field, STEPS, x0=x0, cond=cond).samples
    with torch.inference_mode():
        for batched in (False, True):
            diff = np.abs(tc.sample(x0_t, cond_t, batched).double().numpy() - ref).max()
            assert diff < 1e-3, f"PyTorch and C++ disagree: max |diff| = {diff}"
    print(f"C++ vs PyTorch samples: max |diff| = {diff:.2e}")

    core_sample = _core.denoise.sample_flow
    default_prior = ComposedField(left, right)  # no bimanual prior, unit weights: 2 MLP calls per step
    runs = {
        "cpp_inner": None,
        "cpp_raw": lambda: core_sample(field, x0, cond, STEPS),
        "cpp": lambda: D.sample_flow(field, STEPS, x0=x0, cond=cond),
        "cpp_default_prior": lambda: D.sample_flow(default_prior, STEPS, x0=x0, cond=cond),
        "torch": lambda: tc.sample(x0_t, cond_t, False),
        "torch_batched": lambda: tc.sample(x0_t, cond_t, True),
    }
    # Interleave the contenders repeat by repeat (the shared machine's speed drifts), median per call.
    per = {k: [] for k in runs}
    ratios = []
    with torch.inference_mode():
        for _ in range(args.repeats):
            block = {}
            for k, fn in runs.items():
                if fn is None:
                    block[k] = statistics.median(core_sample(field, x0, cond, STEPS).wall_time_us
                                                 for _ in range(args.calls))
                else:
                    block[k] = time_per_call(fn, args.calls if k.startswith("cpp") else max(args.calls // 4, 10), 1)
                per[k].append(block[k])
            ratios.append(block["torch"] / block["cpp"])
    med = {k: statistics.median(v) for k, v in per.items()}
    ratio = statistics.median(ratios)

    print(f"\nbatch 1, {STEPS} Euler steps, 25 MLP evaluations per action "
          f"(µs/action, median of individually timed calls, {args.repeats} interleaved repeats)")
    print(f"  C++ core, inside C++ (SampleResult.wall_time_us)        {med['cpp_inner']:9.1f}")
    print(f"  C++ core, Python call _core.denoise.sample_flow          {med['cpp_raw']:9.1f}")
    print(f"  C++ core, energyaction.denoise.sample_flow (validated)    {med['cpp']:9.1f}")
    print(f"  PyTorch eager, 5 network calls per step                  {med['torch']:9.1f}")
    print(f"  PyTorch eager, cond/uncond batched (3 calls per step)    {med['torch_batched']:9.1f}")
    print(f"  ratio PyTorch eager / C++ (validated call, per repeat)   {ratio:9.1f}x  "
          f"(range {min(ratios):.1f}-{max(ratios):.1f})")
    print(f"  ratio PyTorch batched-CFG / C++                          {med['torch_batched'] / med['cpp']:9.1f}x")
    print(f"  [info] C++ default prior (10 MLP evaluations/action)     {med['cpp_default_prior']:9.1f}")
    met = ratio >= 10 and med["cpp"] <= 200
    print(f"  goal >= 10x and <= 200 µs/action: {'met' if met else 'NOT met'}")

    B = 256
    xb = rng.standard_normal((B, PRIOR_DIM))
    cb = rng.standard_normal((B, 2 * ARM_COND))
    xb_t, cb_t = torch.from_numpy(xb).float(), torch.from_numpy(cb).float()
    cpp_b = time_per_call(lambda: D.sample_flow(field, STEPS, x0=xb, cond=cb), 5, args.repeats)
    with torch.inference_mode():
        t_b = time_per_call(lambda: tc.sample(xb_t, cb_t, False), 5, args.repeats)
        t_bb = time_per_call(lambda: tc.sample(xb_t, cb_t, True), 5, args.repeats)
    print(f"\nbatch {B} throughput (actions/s; 1 thread for both)")
    print(f"  C++ core            {B / cpp_b * 1e6:12.0f}   ({cpp_b / B:.1f} µs/action)")
    print(f"  PyTorch eager       {B / t_b * 1e6:12.0f}   ({t_b / B:.1f} µs/action)")
    print(f"  PyTorch batched CFG {B / t_bb * 1e6:12.0f}   ({t_bb / B:.1f} µs/action)")
    print(f"  ratio C++ / PyTorch eager {t_b / cpp_b:.2f}x")
    print(f"\nload average during the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
