"""Pinned sampler outputs (issue 16: speed work must keep every result bit-identical).

``cases()`` computes, on fixed seeded networks and inputs, the outputs of every kernel path of the
MLP runtime (batch 1, the small-batch kernels up to 16 rows, the cond/uncond pair path, the
batched path above 16 rows, tails of widths that are not multiples of 8, every layer type) through
network forward/VJP, policies, ComposedField (parallel and sequential) and the flow, DDIM and DDPM
samplers. ``python tests/python/scripts/sampler_golden.py`` (re)writes
``tests/python/golden/sampler_golden.npz`` from the code as it is; tests/python/test_golden.py checks
that the current build reproduces the stored arrays exactly. Regenerate only for an intended
change of results, and say so.
"""
from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / "golden" / "sampler_golden.npz"


def _net(nn, dim, cond, seed, **kw):
    spec = nn.make_denoiser_spec(dim, cond_dim=cond, **kw)
    return nn.Network(spec, nn.init_weights(spec, seed=seed))


def cases():
    """Yield (name, float64 array) in a fixed order."""
    from energyaction import denoise as D
    from energyaction import nn
    from energyaction.compose import ComposedField

    rng = np.random.default_rng(20260)
    # The benchmark's networks (bench_denoise.py): arms 10 + temb 32 + cond 64 -> 256 x3 (mish) -> 10.
    left = _net(nn, 10, 64, 1, hidden=256, depth=4, time_embed_dim=32, activation="mish")
    right = _net(nn, 10, 64, 2, hidden=256, depth=4, time_embed_dim=32, activation="mish")
    prior = _net(nn, 20, 0, 3, hidden=256, depth=4, time_embed_dim=32, activation="mish")
    # Small networks of every layer type, widths with tails (not multiples of 4 or 8).
    small = {
        "gelu": _net(nn, 7, 5, 11, hidden=44, depth=3, time_embed_dim=6, activation="gelu"),
        "silu": _net(nn, 7, 5, 12, hidden=37, depth=4, time_embed_dim=8, activation="silu"),
        "relu": _net(nn, 7, 0, 13, hidden=33, depth=2, time_embed_dim=4, activation="relu"),
        "residual": _net(nn, 7, 5, 14, hidden=48, depth=2, time_embed_dim=8, activation="mish", residual=True),
        "film": _net(nn, 7, 5, 15, hidden=36, depth=2, time_embed_dim=8, activation="silu", film=True,
                     cond_embed_dim=20),
    }
    for name, net in [("arm", left), ("prior", prior)] + sorted(small.items()):
        for B in (1, 2, 3, 5, 8, 16, 17, 40):
            x = rng.standard_normal((B, net.input_dim))
            t = rng.uniform(0, 1, B)
            c = rng.standard_normal((B, net.cond_dim)) if net.cond_dim else None
            yield f"forward/{name}/B{B}", net.forward(x, t, c).astype(np.float64)
            if B in (1, 3, 17):
                g = rng.standard_normal((B, net.output_dim))
                yield f"vjp/{name}/B{B}", net.input_vjp(x, t, c, g).astype(np.float64)
    # Policies: single evaluations (batch-1 workspace path, pair path, batched path).
    for name, net in [("arm", left)] + sorted(small.items()):
        pol = D.FlowPolicy(net)
        for B in (1, 4, 9, 20):
            x = rng.standard_normal((B, net.input_dim))
            c = rng.standard_normal((B, net.cond_dim))
            for use_c in (True, False):
                yield f"policy/{name}/B{B}/c{int(use_c)}", np.stack(pol.evaluate(x, 0.35, c, use_c))
            yield f"flow/{name}/B{B}", D.sample_flow(pol, 4, x0=x, cond=c).samples
    L, R, P = D.FlowPolicy(left), D.FlowPolicy(right), D.FlowPolicy(prior)
    for kw_name, kw in (("prior", {"prior": P}), ("prior_w", {"prior": P, "w_left": 0.3, "w_right": 1.7}),
                        ("default", {}), ("default_w", {"w_left": 1.25, "w_right": 0.5})):
        fields = [ComposedField(L, R, parallel=parallel, **kw) for parallel in (False, True)]
        for B in (1, 2, 3, 8, 9, 17, 64, 256):
            if kw_name != "prior" and B in (2, 9, 256):
                continue
            x0 = rng.standard_normal((B, 20))
            c = rng.standard_normal((B, 128))
            for parallel, field in enumerate(fields):
                # Parallel and sequential evaluation share one stored entry (they must agree).
                yield f"composed/{kw_name}/B{B}/p{parallel}", D.sample_flow(field, 5, x0=x0, cond=c).samples
                if B in (1, 17):
                    yield (f"composed_uncond/{kw_name}/B{B}/p{parallel}",
                           D.sample_flow(field, 5, x0=x0, cond=c, use_condition=False).samples)
                    yield (f"composed_mid/{kw_name}/B{B}/p{parallel}",
                           D.sample_flow_midpoint(field, 3, x0=x0, cond=c).samples)
    sched = D.DiffusionSchedule(100)
    dl, dr = D.DiffusionPolicy(left, sched), D.DiffusionPolicy(right, sched)
    fields = [ComposedField(dl, dr, prior=P, w_left=1.5, w_right=0.75, parallel=parallel) for parallel in (False, True)]
    for B in (1, 7, 33):
        x0 = rng.standard_normal((B, 20))
        c = rng.standard_normal((B, 128))
        for parallel, field in enumerate(fields):
            yield f"ddim/B{B}/p{parallel}", D.sample_ddim(field, sched, 6, eta=0.5, x0=x0, cond=c, seed=4).samples
            yield f"ddpm/B{B}/p{parallel}", D.sample_ddpm(field, sched, 8, x0=x0, cond=c, seed=5).samples

def pinned():
    """cases() with the parallel and sequential entries ("/p1", "/p0") checked equal and merged."""
    arrays = {}
    for name, a in cases():
        a = np.ascontiguousarray(a, dtype=np.float64)
        key = re.sub(r"/p[01]$", "", name)
        if key in arrays:
            if not np.array_equal(arrays[key], a):
                raise AssertionError(f"{name}: parallel and sequential evaluation differ")
            continue
        arrays[key] = a
    return arrays


def main() -> int:
    arrays = pinned()
    DATA.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=DATA.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.replace(tmp, DATA)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    print(f"wrote {len(arrays)} arrays to {DATA} ({DATA.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
