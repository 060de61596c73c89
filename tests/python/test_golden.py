"""Sampler outputs are bit-identical to the pinned values (issue 16: speed work keeps results).

tests/python/golden/sampler_golden.npz was written by tests/python/scripts/sampler_golden.py with the
code before the issue-16 kernels; every network, policy, composition and sampler path it covers
must reproduce it exactly (np.array_equal, not a tolerance), in parallel and sequential evaluation.
The values belong to the default x86-64-v3 (AVX2 + FMA) build: other builds sum in another order.
"""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from energyaction import _core

SCRIPT = Path(__file__).parent / "scripts" / "sampler_golden.py"

pytestmark = pytest.mark.skipif(_core.nn.kernel_isa() != "avx2-fma",
                                reason="pinned values are those of the AVX2/FMA build")


def _golden_module():
    spec = importlib.util.spec_from_file_location("sampler_golden", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_sampler_outputs_match_pinned_values():
    mod = _golden_module()
    stored = np.load(mod.DATA)
    current = mod.pinned()  # also asserts parallel == sequential for every composed entry
    assert sorted(stored.files) == sorted(current), "the set of pinned cases changed"
    diffs = {k: float(np.max(np.abs(stored[k] - current[k]))) for k in stored.files
             if stored[k].shape != current[k].shape or not np.array_equal(stored[k], current[k])}
    assert not diffs, f"{len(diffs)} of {len(stored.files)} pinned outputs changed: {dict(list(diffs.items())[:8])}"
