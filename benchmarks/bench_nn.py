"""MLP runtime benchmark: C++ (energyaction.nn, Eigen float32) vs PyTorch eager, same weights.

Network: make_denoiser_spec(input_dim=10, cond_dim=64, hidden=256, depth=4, time_embed_dim=32,
activation="mish") -> linears 106-256-256-256-10 on concat(x, temb(t), cond) (161,546 params);
the FiLM-residual variant (film=True, cond_embed_dim=128) is timed too.
Both sides single-threaded (torch.set_num_threads(1)). C++ times are measured inside C++
(Network.time_forward_one / time_forward_rows / time_forward); "py call" adds the pybind11 round
trip.
Reports the median of several rounds.

    python benchmarks/bench_nn.py [--quick]   (installed package; EA_BENCH_DEV=1: development tree;
    BENCH_QUICK=1: a seconds-long smoke run, see benchmarks/_bench.py)
"""
import argparse
import statistics
import time

import numpy as np
import torch

import _bench  # noqa: F401  (selects the installed package or the development tree)
from energyaction import nn


def median_time(fn, repeats, rounds):
    """Median over rounds of the mean seconds per call."""
    fn()
    out = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        out.append((time.perf_counter() - t0) / repeats)
    return statistics.median(out)


def bench(label, spec, rounds, reps1, reps256):
    rng = np.random.default_rng(0)
    weights = nn.init_weights(spec, seed=0)
    net = nn.Network(spec, weights)
    tnet = nn.torch_network(spec, weights).eval()
    core = net.core

    x1 = rng.standard_normal(net.input_dim).astype(np.float32)
    c1 = rng.standard_normal(net.cond_dim).astype(np.float32)
    xb = rng.standard_normal((256, net.input_dim)).astype(np.float32)
    tb = rng.uniform(0, 1, 256).astype(np.float32)
    cb = rng.standard_normal((256, net.cond_dim)).astype(np.float32)

    with torch.no_grad():
        tx1, tt1, tc1 = torch.from_numpy(x1[None]), torch.tensor([0.5]), torch.from_numpy(c1[None])
        txb, ttb, tcb = torch.from_numpy(xb), torch.from_numpy(tb), torch.from_numpy(cb)
        err = float(np.abs(tnet(txb, ttb, tcb).numpy() - net.forward(xb, tb, cb)).max())

        cpp1 = statistics.median(core.time_forward_one(x=x1, t=0.5, cond=c1, repeats=reps1) for _ in range(rounds))
        # Conditional + unconditional (condition zeroed) rows of one policy in one call.
        x2, t2 = np.stack([x1, x1]), np.array([0.5, 0.5], np.float32)
        c2 = np.stack([c1, np.zeros_like(c1)])
        cpp2 = statistics.median(core.time_forward_rows(x=x2, t=t2, cond=c2, repeats=reps1) for _ in range(rounds))
        py1 = median_time(lambda: core.forward_one(x=x1, t=0.5, cond=c1), reps1 // 4, rounds)
        torch1 = median_time(lambda: tnet(tx1, tt1, tc1), reps1 // 20, rounds)
        cpp256 = statistics.median(core.time_forward(x=xb, t=tb, cond=cb, repeats=reps256) for _ in range(rounds))
        torch256 = median_time(lambda: tnet(txb, ttb, tcb), reps256, rounds)

    us = 1e6
    print(f"== {label}: {net.num_parameters} params, max |C++ - torch| = {err:.2e}")
    print(f"  batch 1   : C++ {cpp1 * us:8.2f} us (py call {py1 * us:6.2f} us) | torch eager {torch1 * us:8.2f} us"
          f" | torch / C++ = {torch1 / cpp1:6.1f}x")
    print(f"  2 rows    : C++ forward_rows {cpp2 * us:8.2f} us (cond + uncond pair in one call; "
          f"{cpp2 / cpp1:4.2f}x one row)")
    print(f"  batch 256 : C++ {cpp256 * us:8.1f} us ({256 / cpp256 / 1e3:7.1f} k rows/s) | torch eager"
          f" {torch256 * us:8.1f} us ({256 / torch256 / 1e3:7.1f} k rows/s) | torch / C++ = {torch256 / cpp256:5.2f}x")
    return cpp1, cpp2, torch1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(_bench.describe())
    rounds, reps1, reps256 = (3, 400, 20) if args.quick else (7, 2000, 60)
    if _bench.QUICK:
        rounds, reps1, reps256 = 1, 80, 4
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}; C++ single-threaded")
    mlp = nn.make_denoiser_spec(10, cond_dim=64, hidden=256, depth=4, time_embed_dim=32, activation="mish")
    cpp1, cpp2, torch1 = bench("MLP 106-256-256-256-10 (mish)", mlp, rounds, reps1, reps256)
    film = nn.make_denoiser_spec(10, cond_dim=64, hidden=256, depth=4, time_embed_dim=32, activation="mish",
                                 film=True, cond_embed_dim=128)
    bench("FiLM-residual, 4 blocks (mish)", film, rounds, reps1 // 4, reps256 // 4)
    print(f"composed action, 5 steps x 5 MLP evaluations: C++ {25 * cpp1 * 1e6:.0f} us as 25 batch-1 calls, "
          f"{5 * (2 * cpp2 + cpp1) * 1e6:.0f} us with each arm's cond/uncond as one 2-row call; "
          f"torch eager {25 * torch1 * 1e6:.0f} us")


if __name__ == "__main__":
    main()
