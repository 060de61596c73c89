"""Composed bimanual action: C++ core vs PyTorch eager, same weights, same run.

Computation (one action): 5 flow-matching Euler steps, batch 1, of the composed field (docs/design.md §3)
    v = v_bi(x | none) + (v_L(x_L | c_L) - v_L(x_L | none)) + (v_R(x_R | c_R) - v_R(x_R | none)),
i.e. 5 field (MLP) evaluations per step, 25 per action, over three networks: left arm, right arm
(condition dropped = zero condition, as in classifier-free guidance) and the bimanual prior.

Networks, built with ``energyaction.nn.make_denoiser_spec`` (exact spec printed at start):
    arm:   x (10) ++ sinusoidal temb(t) (32, time_scale 1, max_period 1e4, freq_shift 1) ++ cond (64)
           -> linear 256 -> mish -> linear 256 -> mish -> linear 256 -> mish -> linear 10
    prior: x (20) ++ temb(t) (32) -> the same 256-wide trunk -> linear 20
(width 256, depth 4 = four linear layers), float32, PyTorch-default initialisation (seeded).

Threads. C++ core: the default ComposedField(parallel=True on a multi-core machine) evaluates the
right arm on one persistent helper thread while the calling thread evaluates the prior and the
left arm (2 threads); the single-thread figure (parallel=False) is printed too. PyTorch eager at
batch 1 is timed twice, with its default intra-op thread pool (torch.get_num_threads(), printed;
2 on the 2-core machine) and with 1 thread (on a loaded machine its 2-thread pool can be far
slower); the ratios use the faster of the two in each repeat. The CFG-batched row runs with 1
thread; at batch 256 the faster of the two thread counts is reported.

Baseline: a hand-written PyTorch eager implementation of the identical computation (F.linear,
F.mish, torch.cat; no per-layer interpreter) with the same weights, under torch.inference_mode;
its samples are checked against the C++ ones. A second PyTorch variant batches each arm's
conditional and unconditional rows into one forward call (3 network calls per step instead of
5), as CFG implementations often do.

Busy core (``--busy``, default on): the batch-1 rows of both C++ configurations are timed again,
interleaved, while a ``python -c 'while True: pass'`` subprocess keeps one core busy, so the
figure shows what the helper thread costs or buys when the other core is taken.

Run: ``python benchmarks/bench_denoise.py`` (installed package; ``EA_BENCH_DEV=1`` for the development
tree and its build/dev core, ``BENCH_QUICK=1`` for a seconds-long smoke run, see benchmarks/_bench.py). Prints µs/action for each, the ratios, and batch-256
throughput. Goals (issue 16, 2-core machine):
batch 1: <= 100 µs per action and >= 10x PyTorch eager (C++ default vs the faster PyTorch eager),
single-threaded <= 150 µs; with the other core busy the default no slower than single-threaded;
batch 256: >= 4x PyTorch eager.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

import _bench  # noqa: F401  (selects the installed package or the development tree)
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


def cpu_model() -> str:
    """CPU model name (lscpu's "Model name"), for the figures' machine."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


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
    ap.add_argument("--busy", type=int, default=1, help="1: also time batch 1 with one core kept busy")
    args = ap.parse_args(argv)
    if _bench.QUICK:
        args.calls, args.repeats = 2, 1
    print(_bench.describe())
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores")

    import torch

    load_before = os.getloadavg()[0]
    if _bench.QUICK:  # a 2-thread pool on a loaded machine can take seconds per sample
        torch.set_num_threads(1)
    torch_threads = torch.get_num_threads()  # default intra-op pool, left as is
    arm_spec, prior_spec, nets = build()
    print("arm spec:  ", " -> ".join(f"{L['type']}" + (f"[{L['out_features']}]" if L["type"] == "linear" else "")
                                    for L in arm_spec if L["type"] not in ("input",)))
    print(f"arm: x {ARM_DIM} + temb {TEMB} + cond {ARM_COND} -> {HIDDEN} x{DEPTH - 1} (mish) -> {ARM_DIM}; "
          f"{nets['left'].num_parameters} params. prior: x {PRIOR_DIM} + temb {TEMB} -> {HIDDEN} x{DEPTH - 1} -> "
          f"{PRIOR_DIM}; {nets['prior'].num_parameters} params")
    left, right, prior = (D.FlowPolicy(nets[k]) for k in ("left", "right", "prior"))
    field = ComposedField(left, right, prior)  # default: parallel on a multi-core machine
    single = ComposedField(left, right, prior, parallel=False)
    cpp_threads = 2 if field.parallel else 1
    tc = TorchComposed(nets, torch)

    rng = np.random.default_rng(0)
    x0 = rng.standard_normal((1, PRIOR_DIM))
    cond = rng.standard_normal((1, 2 * ARM_COND))
    x0_t, cond_t = torch.from_numpy(x0).float(), torch.from_numpy(cond).float()

    # Same computation: C++ and PyTorch samples agree (float32 rounding only).
    ref = D.sample_flow(field, STEPS, x0=x0, cond=cond).samples
    assert np.array_equal(ref, D.sample_flow(single, STEPS, x0=x0, cond=cond).samples), "parallel != sequential"
    with torch.inference_mode():
        for batched in (False, True):
            diff = np.abs(tc.sample(x0_t, cond_t, batched).double().numpy() - ref).max()
            assert diff < 1e-3, f"PyTorch and C++ disagree: max |diff| = {diff}"
    print(f"C++ vs PyTorch samples: max |diff| = {diff:.2e}")

    core_sample = _core.denoise.sample_flow
    default_prior = ComposedField(left, right)  # no bimanual prior, unit weights: 2 MLP calls per step
    runs = {
        "cpp_inner": field,
        "cpp_inner_1t": single,
        "cpp_raw": lambda: core_sample(field, x0, cond, STEPS),
        "cpp": lambda: D.sample_flow(field, STEPS, x0=x0, cond=cond),
        "cpp_1t": lambda: D.sample_flow(single, STEPS, x0=x0, cond=cond),
        "cpp_default_prior": lambda: D.sample_flow(default_prior, STEPS, x0=x0, cond=cond),
        "torch_1t": lambda: tc.sample(x0_t, cond_t, False),
        "torch_batched": lambda: tc.sample(x0_t, cond_t, True),
        "torch": lambda: tc.sample(x0_t, cond_t, False),
    }
    # PyTorch threads per row: "torch" runs with the default intra-op pool, the others with 1 thread.
    row_threads = {k: (torch_threads if k == "torch" else 1) for k in runs if k.startswith("torch")}
    # Interleave the contenders repeat by repeat (the shared machine's speed drifts), median per call.
    per = {k: [] for k in runs}
    ratios, ratios_1t = [], []
    with torch.inference_mode():
        for _ in range(args.repeats):
            block = {}
            for k, fn in runs.items():
                if not callable(fn):
                    block[k] = statistics.median(core_sample(fn, x0, cond, STEPS).wall_time_us
                                                 for _ in range(args.calls))
                elif k in row_threads:
                    torch.set_num_threads(row_threads[k])
                    block[k] = time_per_call(fn, max(args.calls // (4 if row_threads[k] == 1 else 20), 5), 1)
                    torch.set_num_threads(torch_threads)
                else:
                    block[k] = time_per_call(fn, args.calls, 1)
                per[k].append(block[k])
            # Baseline of the ratios: the faster PyTorch eager configuration of this repeat.
            best_torch = min(block["torch"], block["torch_1t"])
            ratios.append(best_torch / block["cpp"])
            ratios_1t.append(best_torch / block["cpp_1t"])
    med = {k: statistics.median(v) for k, v in per.items()}
    ratio = statistics.median(ratios)

    print(f"\nbatch 1, {STEPS} Euler steps, 25 MLP evaluations per action "
          f"(µs/action, median of individually timed calls, {args.repeats} interleaved repeats)")
    print(f"threads: C++ default {cpp_threads} (parallel={field.parallel}: right arm on a helper thread), "
          f"C++ single 1 (parallel=False); PyTorch {torch_threads} (its default intra-op threads) and 1")
    print(f"  C++ core, default, inside C++ (SampleResult.wall_time_us)   {med['cpp_inner']:9.1f}")
    print(f"  C++ core, single thread, inside C++                        {med['cpp_inner_1t']:9.1f}")
    print(f"  C++ core, default, Python call _core.denoise.sample_flow   {med['cpp_raw']:9.1f}")
    print(f"  C++ core, default, energyaction.denoise.sample_flow        {med['cpp']:9.1f}")
    print(f"  C++ core, single thread, energyaction.denoise.sample_flow  {med['cpp_1t']:9.1f}")
    print(f"  PyTorch eager, 5 network calls per step, {torch_threads} threads (default) {med['torch']:9.1f}")
    print(f"  PyTorch eager, 5 network calls per step, 1 thread            {med['torch_1t']:9.1f}")
    print(f"  PyTorch eager, cond/uncond batched (3 calls), 1 thread        {med['torch_batched']:9.1f}")
    print("  (ratios below: the faster of the two PyTorch eager rows, per repeat, over C++)")
    print(f"  ratio PyTorch eager / C++ default (validated, per repeat)  {ratio:9.1f}x  "
          f"(range {min(ratios):.1f}-{max(ratios):.1f})")
    print(f"  ratio PyTorch eager / C++ single thread                    {statistics.median(ratios_1t):9.1f}x")
    print(f"  ratio PyTorch batched-CFG / C++ default                    {med['torch_batched'] / med['cpp']:9.1f}x")
    print(f"  [info] C++ default prior (10 MLP evaluations/action)       {med['cpp_default_prior']:9.1f}")
    met = ratio >= 10 and med["cpp"] <= 100
    print(f"  goal >= 10x and <= 100 µs/action (C++ default vs PyTorch eager): {'met' if met else 'NOT met'}")
    print(f"  goal single-threaded <= 150 µs/action: {'met' if med['cpp_1t'] <= 150 else 'NOT met'}")

    if args.busy:
        # One core kept busy by another process: the default (helper thread) against single-threaded.
        burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            time.sleep(0.2)
            busy = {"cpp": [], "cpp_1t": []}
            for _ in range(args.repeats):
                for k in busy:
                    busy[k].append(time_per_call(runs[k], args.calls, 1))
        finally:
            burner.kill()
            burner.wait()
        b_par, b_one = statistics.median(busy["cpp"]), statistics.median(busy["cpp_1t"])
        per_repeat = [p / o for p, o in zip(busy["cpp"], busy["cpp_1t"])]
        print(f"\nbatch 1 with one core busy (a 'while True: pass' process; {args.repeats} interleaved repeats)")
        print(f"  C++ core, default (helper thread)   {b_par:9.1f}   (range {min(busy['cpp']):.1f}-{max(busy['cpp']):.1f})")
        print(f"  C++ core, single thread             {b_one:9.1f}   (range {min(busy['cpp_1t']):.1f}-{max(busy['cpp_1t']):.1f})")
        print(f"  default / single thread             {b_par / b_one:9.2f}x  (range {min(per_repeat):.2f}-{max(per_repeat):.2f}; "
              f"goal <= 1: the helper costs nothing)")

    B = 256
    xb = rng.standard_normal((B, PRIOR_DIM))
    cb = rng.standard_normal((B, 2 * ARM_COND))
    xb_t, cb_t = torch.from_numpy(xb).float(), torch.from_numpy(cb).float()
    nb = 1 if _bench.QUICK else 5
    cpp_b = time_per_call(lambda: D.sample_flow(field, STEPS, x0=xb, cond=cb), nb, args.repeats)
    cpp_b1 = time_per_call(lambda: D.sample_flow(single, STEPS, x0=xb, cond=cb), nb, args.repeats)

    def torch_best(batched):
        """(µs per call, threads) of the faster of PyTorch's default pool and 1 thread."""
        out = []
        for n in sorted({1, torch_threads}):
            torch.set_num_threads(n)
            out.append((time_per_call(lambda: tc.sample(xb_t, cb_t, batched), 1 if _bench.QUICK else 3,
                                      1 if _bench.QUICK else 3), n))
        torch.set_num_threads(torch_threads)
        return min(out)

    with torch.inference_mode():
        t_b, n_b = torch_best(False)
        t_bb, n_bb = torch_best(True)
    print(f"\nbatch {B} throughput (actions/s; PyTorch: the faster of {torch_threads} threads and 1)")
    print(f"  C++ core, default ({cpp_threads} threads) {B / cpp_b * 1e6:12.0f}   ({cpp_b / B:.1f} µs/action)")
    print(f"  C++ core, 1 thread        {B / cpp_b1 * 1e6:12.0f}   ({cpp_b1 / B:.1f} µs/action)")
    print(f"  PyTorch eager ({n_b} thr)     {B / t_b * 1e6:12.0f}   ({t_b / B:.1f} µs/action)")
    print(f"  PyTorch batched CFG ({n_bb} thr) {B / t_bb * 1e6:9.0f}   ({t_bb / B:.1f} µs/action)")
    print(f"  ratio C++ / PyTorch eager {t_b / cpp_b:.2f}x   (goal >= 4x: {'met' if t_b / cpp_b >= 4 else 'NOT met'})")
    print(f"\nload average (1 min): {load_before:.2f} before the run, {os.getloadavg()[0]:.2f} after it "
          f"(this benchmark itself adds up to 2), on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
