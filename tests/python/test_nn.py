"""energyaction.nn: C++ MLP runtime against an independent NumPy implementation, VJP against
finite differences, validation, files, and the PyTorch twin."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.special import erf

from energyaction import nn

ACTS = ["relu", "silu", "gelu", "mish"]


# ---------------------------------------------------------------------- independent reference
def ref_act(typ, a):
    if typ == "relu":
        return np.maximum(a, 0.0)
    if typ == "silu":
        return a / (1.0 + np.exp(-a))
    if typ == "gelu":
        return 0.5 * a * (1.0 + erf(a / np.sqrt(2.0)))
    if typ == "mish":
        return a * np.tanh(np.logaddexp(0.0, a))
    raise AssertionError(typ)


def ref_forward(spec, weights, x, t=None, cond=None):
    """float64 NumPy evaluation of a spec, written from the format description only."""
    W = {k: np.asarray(v, dtype=np.float64) for k, v in weights.items()}
    B = x.shape[0]
    env = {}
    for L in spec:
        typ = L["type"]
        if typ == "input":
            env[L["output"]] = {"x": np.asarray(x, np.float64),
                                "t": None if t is None else np.asarray(t, np.float64).reshape(B, 1),
                                "cond": np.zeros((B, 0)) if cond is None else np.asarray(cond, np.float64)}[L["output"]]
            continue
        a = [env[n] for n in L["inputs"]]
        if typ == "linear":
            y = a[0] @ W[L["name"] + ".weight"].T
            if L.get("bias", True):
                y = y + W[L["name"] + ".bias"]
        elif typ in ACTS:
            y = ref_act(typ, a[0])
        elif typ == "layer_norm":
            mu = a[0].mean(axis=1, keepdims=True)
            var = ((a[0] - mu) ** 2).mean(axis=1, keepdims=True)
            y = (a[0] - mu) / np.sqrt(var + L.get("eps", 1e-5))
            if L.get("affine", True):
                y = y * W[L["name"] + ".weight"] + W[L["name"] + ".bias"]
        elif typ == "time_embedding":
            h = L["dim"] // 2
            shift = L.get("freq_shift", 1.0)
            freqs = np.exp(-np.log(L.get("max_period", 10000.0)) * np.arange(h) / (h - shift))
            arg = L.get("time_scale", 1.0) * a[0] * freqs[None, :]
            parts = [np.cos(arg), np.sin(arg)] if L.get("cos_first", False) else [np.sin(arg), np.cos(arg)]
            y = np.concatenate(parts, axis=1)
        elif typ == "concat":
            y = np.concatenate(a, axis=1)
        elif typ == "add":
            y = sum(a[1:], a[0])
        elif typ == "film":
            H = a[0].shape[1]
            y = a[0] * (L.get("scale_offset", 1.0) + a[1][:, :H]) + a[1][:, H:]
        else:
            raise AssertionError(typ)
        env[L["output"]] = y
    return env[spec[-1]["output"]]


def randomize_norms(weights, rng):
    """Non-trivial LayerNorm affine parameters (init_weights gives 1 / 0)."""
    out = dict(weights)
    for k, v in weights.items():
        if "_norm." in k:
            out[k] = (v + 0.3 * rng.standard_normal(v.shape)).astype(np.float32)
    return out


def inputs(rng, net, B):
    x = rng.standard_normal((B, net.input_dim)).astype(np.float32)
    t = rng.uniform(0.0, 1.0, B).astype(np.float32) if net.uses_time else None
    cond = rng.standard_normal((B, net.cond_dim)).astype(np.float32) if net.cond_dim else None
    return x, t, cond


def lin(name, inp, nin, nout, bias=True):
    return {"type": "linear", "name": name, "inputs": [inp], "output": name, "in_features": nin,
            "out_features": nout, "bias": bias}


def rand_w(rng, *shape, scale=0.5):
    return (scale * rng.standard_normal(shape)).astype(np.float32)


# ---------------------------------------------------------------------- every layer type
def single_layer_cases(rng):
    X = {"type": "input", "output": "x", "dim": 6}
    cases = {
        "linear": ([X, lin("l", "x", 6, 5)], {"l.weight": rand_w(rng, 5, 6), "l.bias": rand_w(rng, 5)}),
        "linear_nobias": ([X, lin("l", "x", 6, 4, bias=False)], {"l.weight": rand_w(rng, 4, 6)}),
        "layer_norm": ([X, {"type": "layer_norm", "name": "n", "inputs": ["x"], "output": "y", "dim": 6, "eps": 1e-3}],
                       {"n.weight": rand_w(rng, 6) + 1, "n.bias": rand_w(rng, 6)}),
        "layer_norm_plain": ([X, {"type": "layer_norm", "inputs": ["x"], "output": "y", "dim": 6, "affine": False}], {}),
        "concat": ([X, {"type": "input", "output": "cond", "dim": 3},
                    {"type": "concat", "inputs": ["cond", "x", "cond"], "output": "y"}], {}),
        "add": ([X, lin("a", "x", 6, 6), {"type": "add", "inputs": ["x", "a", "x"], "output": "y"}],
                {"a.weight": rand_w(rng, 6, 6), "a.bias": rand_w(rng, 6)}),
        "film": ([X, {"type": "input", "output": "cond", "dim": 12},
                  {"type": "film", "inputs": ["x", "cond"], "output": "y"}], {}),
        "film_offset0": ([X, {"type": "input", "output": "cond", "dim": 12},
                          {"type": "film", "inputs": ["x", "cond"], "output": "y", "scale_offset": 0.0}], {}),
    }
    for act in ACTS:
        cases[act] = ([X, {"type": act, "inputs": ["x"], "output": "y"}], {})
    for shift, cos_first, scale in [(1.0, False, 1.0), (0.0, True, 100.0), (0.5, False, 7.5)]:
        te = {"type": "time_embedding", "inputs": ["t"], "output": "te", "dim": 10, "freq_shift": shift,
              "cos_first": cos_first, "time_scale": scale, "max_period": 1000.0}
        cases[f"time_embedding_{shift}_{cos_first}"] = (
            [X, {"type": "input", "output": "t"}, te, {"type": "concat", "inputs": ["x", "te"], "output": "y"}], {})
    return cases


@pytest.mark.parametrize("case", sorted(single_layer_cases(np.random.default_rng(0))))
def test_each_layer_type_matches_numpy(case, rng):
    spec, w = single_layer_cases(np.random.default_rng(1))[case]
    net = nn.Network(spec, w)
    x, t, cond = inputs(rng, net, 7)
    if cond is not None:
        cond *= 0.5
    got = net.forward(x, t, cond)
    ref = ref_forward(spec, w, x, t, cond)
    assert got.dtype == np.float32 and got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-5)


def test_activations_extreme_values():
    x = np.array([[-80.0, -20.0, -5.0, -1e-3, 0.0, 1e-3, 3.0, 19.9, 20.1, 60.0]], np.float32)
    for act in ACTS:
        net = nn.Network([{"type": "input", "output": "x", "dim": 10}, {"type": act, "inputs": ["x"], "output": "y"}], {})
        got = net.forward(x)
        ref = ref_act(act, x.astype(np.float64))
        assert np.all(np.isfinite(got)), act
        np.testing.assert_allclose(got, ref, rtol=2e-6, atol=1e-6, err_msg=act)


FILM_BLOCK_SPEC = [  # the FiLM residual block of the nn module docstring, on a 2-layer stem
    {"type": "input", "output": "x", "dim": 5},
    {"type": "input", "output": "t"},
    {"type": "input", "output": "cond", "dim": 3},
    {"type": "time_embedding", "inputs": ["t"], "output": "temb", "dim": 8, "time_scale": 10.0},
    {"type": "concat", "inputs": ["temb", "cond"], "output": "c"},
    {"type": "linear", "name": "emb_fc", "inputs": ["c"], "output": "e0", "in_features": 11, "out_features": 16},
    {"type": "silu", "inputs": ["e0"], "output": "emb"},
    {"type": "linear", "name": "stem", "inputs": ["x"], "output": "h", "in_features": 5, "out_features": 32},
    {"type": "layer_norm", "name": "b0_norm", "inputs": ["h"], "output": "u0", "dim": 32},
    {"type": "linear", "name": "b0_film", "inputs": ["emb"], "output": "p0", "in_features": 16, "out_features": 64},
    {"type": "film", "inputs": ["u0", "p0"], "output": "u1"},
    {"type": "mish", "inputs": ["u1"], "output": "u2"},
    {"type": "linear", "name": "b0_fc", "inputs": ["u2"], "output": "u3", "in_features": 32, "out_features": 32},
    {"type": "add", "inputs": ["h", "u3"], "output": "h1"},
    {"type": "gelu", "inputs": ["h1"], "output": "h2"},
    {"type": "linear", "name": "out", "inputs": ["h2"], "output": "y", "in_features": 32, "out_features": 5},
]


def test_handwritten_film_residual_net_matches_numpy(rng):
    w = randomize_norms(nn.init_weights(FILM_BLOCK_SPEC, seed=3), rng)
    net = nn.Network(FILM_BLOCK_SPEC, w)
    assert (net.input_dim, net.cond_dim, net.uses_time, net.output_dim) == (5, 3, True, 5)
    x, t, cond = inputs(rng, net, 16)
    np.testing.assert_allclose(net.forward(x, t, cond), ref_forward(FILM_BLOCK_SPEC, w, x, t, cond), rtol=0, atol=1e-5)


DENOISER_VARIANTS = [
    dict(film=True, cond_dim=7, time_embed_dim=16, cond_embed_dim=24),
    dict(film=True, cond_dim=0, time_embed_dim=16),
    dict(film=True, cond_dim=7, time_embed_dim=0),
    dict(residual=True, cond_dim=7, time_embed_dim=16),
    dict(cond_dim=7, time_embed_dim=16),
    dict(cond_dim=0, time_embed_dim=0),
]


@pytest.mark.parametrize("act", ACTS)
@pytest.mark.parametrize("variant", range(len(DENOISER_VARIANTS)))
def test_denoiser_nets_match_numpy(act, variant, rng):
    spec = nn.make_denoiser_spec(10, hidden=48, depth=3, activation=act, time_scale=50.0, **DENOISER_VARIANTS[variant])
    w = randomize_norms(nn.init_weights(spec, seed=variant), rng)
    net = nn.Network(spec, w)
    x, t, cond = inputs(rng, net, 12)
    got = net.forward(x, t, cond)
    assert got.shape == (12, 10)
    np.testing.assert_allclose(got, ref_forward(spec, w, x, t, cond), rtol=0, atol=1e-5)


@pytest.mark.parametrize("B", [1, 2, 3, 16, 17, 64])
def test_batch_sizes_match_numpy(B, rng):
    """Batch 1 (GEMV), 2..16 (two-row kernel), > 16 (GEMM) all equal the reference."""
    spec = nn.make_denoiser_spec(10, cond_dim=5, hidden=40, depth=3, film=True, time_scale=20.0)
    w = randomize_norms(nn.init_weights(spec, seed=B), rng)
    net = nn.Network(spec, w)
    x, t, cond = inputs(rng, net, B)
    np.testing.assert_allclose(net.forward(x, t, cond), ref_forward(spec, w, x, t, cond), rtol=0, atol=1e-5)


def test_denoiser_spec_structure():
    mlp = nn.make_denoiser_spec(10, cond_dim=6, hidden=256, depth=4, time_embed_dim=32)
    lins = [L for L in mlp if L["type"] == "linear"]
    assert [(L["in_features"], L["out_features"]) for L in lins] == [(48, 256), (256, 256), (256, 256), (256, 10)]
    film = nn.make_denoiser_spec(10, cond_dim=6, hidden=64, depth=2, film=True, output_dim=3, cond_embed_dim=32)
    names = [L["name"] for L in film if L["type"] == "linear"]
    assert names == ["emb_fc1", "emb_fc2", "in", "b0_film", "b0_fc", "b1_film", "b1_fc", "out"]
    assert sum(L["type"] == "film" for L in film) == 2 and sum(L["type"] == "add" for L in film) == 2
    assert nn.Network(film, nn.init_weights(film)).output_dim == 3
    with pytest.raises(ValueError, match="activation"):
        nn.make_denoiser_spec(10, activation="tanh")
    with pytest.raises(ValueError, match="depth"):
        nn.make_denoiser_spec(10, depth=0)
    with pytest.raises(ValueError, match="film"):
        nn.make_denoiser_spec(10, film=True, time_embed_dim=0, cond_dim=0)
    with pytest.raises(ValueError, match="output_dim"):
        nn.make_denoiser_spec(10, output_dim=0)


def test_init_weights_deterministic_and_torch_like():
    spec = nn.make_denoiser_spec(10, cond_dim=4, hidden=64, depth=2, residual=True)
    a, b, c = nn.init_weights(spec, 5), nn.init_weights(spec, 5), nn.init_weights(spec, 6)
    assert a.keys() == b.keys()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["in.weight"], c["in.weight"])
    bound = 1 / np.sqrt(10 + 32 + 4)
    assert np.abs(a["in.weight"]).max() <= bound and np.abs(a["in.weight"]).max() > 0.9 * bound
    assert a["b0_norm.weight"].shape == (64,) and np.all(a["b0_norm.weight"] == 1)


# ---------------------------------------------------------------------- VJP
@pytest.mark.parametrize("act", ACTS)
@pytest.mark.parametrize("variant", [0, 3, 4])
def test_input_vjp_matches_finite_differences(act, variant, rng):
    spec = nn.make_denoiser_spec(6, hidden=24, depth=2, activation=act, time_scale=5.0, **DENOISER_VARIANTS[variant])
    w = randomize_norms(nn.init_weights(spec, seed=1), rng)
    net = nn.Network(spec, w)
    x, t, cond = inputs(rng, net, 4)
    g = rng.standard_normal((4, 6)).astype(np.float32)
    vjp = net.input_vjp(x, t, cond, g)
    assert vjp.shape == (4, 6) and vjp.dtype == np.float32
    # Central differences of the float64 reference (h small: exact to ~1e-8) ...
    h = 1e-5
    fd = np.zeros((4, 6))
    for k in range(6):
        e = np.zeros((1, 6))
        e[0, k] = h
        fp = ref_forward(spec, w, x + e, t, cond)
        fm = ref_forward(spec, w, x - e, t, cond)
        fd[:, k] = ((fp - fm) * g).sum(axis=1) / (2 * h)
    np.testing.assert_allclose(vjp, fd, rtol=1e-4, atol=1e-4)
    # ... and of the C++ float32 forward itself (h large enough for float32; smooth activations
    # only: a ReLU kink inside [x-h, x+h] breaks this difference quotient).
    if act == "relu":
        return
    h32 = 1e-2
    fd32 = np.zeros((4, 6))
    for k in range(6):
        e = np.zeros((1, 6), np.float32)
        e[0, k] = h32
        fd32[:, k] = ((net.forward(x + e, t, cond) - net.forward(x - e, t, cond)) * g).sum(axis=1) / (2 * h32)
    np.testing.assert_allclose(vjp, fd32, rtol=3e-3, atol=3e-3)


def test_input_vjp_single_row_and_handwritten_net(rng):
    w = randomize_norms(nn.init_weights(FILM_BLOCK_SPEC, seed=4), rng)
    net = nn.Network(FILM_BLOCK_SPEC, w)
    x, t, cond = inputs(rng, net, 3)
    g = rng.standard_normal((3, 5)).astype(np.float32)
    full = net.input_vjp(x, t, cond, g)
    one = net.input_vjp(x[1], t[1], cond[1], g[1])
    assert one.shape == (5,)
    np.testing.assert_allclose(one, full[1], rtol=1e-6, atol=1e-6)
    h = 1e-5
    for k in range(5):
        e = np.zeros((1, 5))
        e[0, k] = h
        fd = ((ref_forward(FILM_BLOCK_SPEC, w, x + e, t, cond) - ref_forward(FILM_BLOCK_SPEC, w, x - e, t, cond)) * g).sum(1) / (2 * h)
        np.testing.assert_allclose(full[:, k], fd, rtol=1e-4, atol=1e-4)


def test_core_forward_one_equals_batched(rng):
    spec = nn.make_denoiser_spec(10, cond_dim=5, hidden=32, depth=2, film=True)
    net = nn.Network(spec, nn.init_weights(spec, 2))
    x, t, cond = inputs(rng, net, 5)
    batched = net.forward(x, t, cond)
    for r in range(5):
        np.testing.assert_allclose(net.core.forward_one(x=x[r], t=float(t[r]), cond=cond[r]), batched[r], atol=1e-6)


# ---------------------------------------------------------------------- call validation
def small_net():
    spec = nn.make_denoiser_spec(4, cond_dim=3, hidden=8, depth=2)
    return nn.Network(spec, nn.init_weights(spec, 0))


def test_forward_accepts_dtypes_rows_and_broadcasts(rng):
    net = small_net()
    x = rng.standard_normal((3, 4))
    t = np.array([0.1, 0.5, 0.9])
    cond = rng.standard_normal((3, 3))
    ref = net.forward(x.astype(np.float32), t.astype(np.float32), cond.astype(np.float32))
    np.testing.assert_array_equal(net.forward(x, t, cond), ref)          # float64 accepted
    np.testing.assert_array_equal(net(x, t, cond), ref)
    # One row (batch 1 takes the matrix-vector path: same values up to float32 rounding).
    np.testing.assert_allclose(net.forward(x[1], t[1], cond[1]), ref[1], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(net.forward(x, t.reshape(3, 1), cond), ref)
    same_t = net.forward(x, 0.5, cond)
    np.testing.assert_array_equal(same_t, net.forward(x, np.full(3, 0.5), cond))
    np.testing.assert_array_equal(net.forward(x, t, cond[0]), net.forward(x, t, np.tile(cond[0], (3, 1))))
    xi = np.arange(12).reshape(3, 4)
    np.testing.assert_array_equal(net.forward(xi, t, cond), net.forward(xi.astype(np.float32), t, cond))
    assert net.forward(np.zeros((0, 4)), np.zeros(0), np.zeros((0, 3))).shape == (0, 4)


@pytest.mark.parametrize("kwargs, match", [
    (dict(x=np.zeros((2, 5))), r"x: expected shape \(B, 4\)"),
    (dict(x=np.zeros((2, 2, 4))), r"x: expected shape"),
    (dict(x=np.array([[0, np.nan, 0, 0]] * 2)), r"x: expected finite"),
    (dict(x=np.array([["a"] * 4] * 2)), r"x: expected real numbers"),
    (dict(t=None), r"t: required"),
    (dict(t=np.zeros(3)), r"t: expected a scalar or shape \(2,\)"),
    (dict(t=np.array([0.0, np.inf])), r"t: expected finite"),
    (dict(cond=None), r"cond: required"),
    (dict(cond=np.zeros((2, 2))), r"cond: expected shape \(2, 3\)"),
    (dict(cond=np.full((2, 3), np.nan)), r"cond: expected finite"),
])
def test_forward_rejects_bad_input(kwargs, match):
    net = small_net()
    args = dict(x=np.zeros((2, 4)), t=np.zeros(2), cond=np.zeros((2, 3)))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        net.forward(**args)


def test_vjp_and_unconditional_validation():
    net = small_net()
    with pytest.raises(ValueError, match=r"out_grad: expected shape \(2, 4\)"):
        net.input_vjp(np.zeros((2, 4)), np.zeros(2), np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="out_grad: required"):
        net.input_vjp(np.zeros((2, 4)), np.zeros(2), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="out_grad: expected finite"):
        net.input_vjp(np.zeros((2, 4)), np.zeros(2), np.zeros((2, 3)), np.full((2, 4), np.nan))
    spec = nn.make_denoiser_spec(4, hidden=8, depth=2, time_embed_dim=0)
    unc = nn.Network(spec, nn.init_weights(spec))
    assert unc.forward(np.zeros((2, 4))).shape == (2, 4)
    assert unc.forward(np.zeros((2, 4)), t=0.3).shape == (2, 4)  # t ignored without a time input
    with pytest.raises(ValueError, match="cond: the network takes no condition"):
        unc.forward(np.zeros((2, 4)), cond=np.zeros((2, 1)))


# ---------------------------------------------------------------------- spec / weight validation
def base():
    spec = [{"type": "input", "output": "x", "dim": 3}, lin("fc", "x", 3, 2), {"type": "relu", "inputs": ["fc"], "output": "y"}]
    w = {"fc.weight": np.ones((2, 3), np.float32), "fc.bias": np.zeros(2, np.float32)}
    return spec, w


def test_base_is_valid():
    spec, w = base()
    net = nn.Network(spec, w)
    assert net.num_parameters == 8
    np.testing.assert_array_equal(net.forward(np.array([1.0, 2.0, -4.0])), [0.0, 0.0])
    np.testing.assert_array_equal(net.forward(np.array([1.0, 2.0, 4.0])), [7.0, 7.0])


@pytest.mark.parametrize("mutate, match", [
    (lambda s, w: w.update({"fc.weight": np.ones((3, 2))}), r"spec\[1\] 'fc' \(linear\): weights\['fc.weight'\]: expected shape \(2, 3\), got \(3, 2\)"),
    (lambda s, w: w.update({"fc.bias": np.zeros(3)}), r"weights\['fc.bias'\]: expected shape \(2,\), got \(3,\)"),
    (lambda s, w: w.update({"fc.bias": np.zeros((1, 2))}), r"weights\['fc.bias'\]: expected a 1-D array, got shape \(1, 2\)"),
    (lambda s, w: w["fc.weight"].__setitem__((1, 2), np.nan), r"spec\[1\] 'fc' \(linear\): weights\['fc.weight'\]: expected finite values \(found nan at index \(1, 2\)\)"),
    (lambda s, w: w["fc.bias"].__setitem__(0, np.inf), r"weights\['fc.bias'\]: expected finite values \(found inf at index 0\)"),
    (lambda s, w: w.pop("fc.bias"), r"spec\[1\] 'fc' \(linear\): missing weight 'fc.bias' \(expected shape \(2,\)\)"),
    (lambda s, w: w.update({"fc2.weight": np.ones((2, 2))}), r"weights\['fc2.weight'\]: not used by any layer"),
    (lambda s, w: w.update({"fc.weight": np.array([["a"] * 3] * 2)}), r"weights\['fc.weight'\]: expected real numbers"),
    (lambda s, w: s[2].update({"type": "tanhh"}), r"spec\[2\] \(tanhh\): unknown layer type 'tanhh'"),
    (lambda s, w: s[1].update({"out_feature": 2}), r"spec\[1\] 'fc' \(linear\): unknown key 'out_feature'"),
    (lambda s, w: s[1].pop("in_features"), r"spec\[1\] 'fc' \(linear\): missing required key 'in_features'"),
    (lambda s, w: s[1].update({"in_features": 4}), r"spec\[1\] 'fc' \(linear\): in_features: expected 3 \(width of input 'x'\), got 4"),
    (lambda s, w: s[1].update({"out_features": 2.0}), r"'out_features' must be an integer"),
    (lambda s, w: s[1].update({"bias": 1}), r"'bias' must be a bool"),
    (lambda s, w: s[2].update({"inputs": ["nope"]}), r"spec\[2\] \(relu\): inputs: tensor 'nope' is not defined"),
    (lambda s, w: s[2].update({"output": "fc"}), r"output: tensor 'fc' is already defined"),
    (lambda s, w: s.append({"type": "relu", "inputs": ["fc"], "output": "z"}), r"tensor 'y' is defined but never used"),
    (lambda s, w: s.pop(0), r"tensor 'x' is not defined"),
    (lambda s, w: s[0].update({"output": "z"}), r"an input layer defines 'x', 't' or 'cond'"),
    (lambda s, w: s.__setitem__(2, "relu"), r"spec\[2\]: expected a dict"),
    (lambda s, w: s[2].update({"type": None}), r"spec\[2\]: 'type' must be a string"),
])
def test_malformed_specs_raise_value_error(mutate, match):
    spec, w = base()
    mutate(spec, w)
    with pytest.raises(ValueError, match=match):
        nn.Network(spec, w)


def test_more_malformed_specs():
    X = {"type": "input", "output": "x", "dim": 4}
    with pytest.raises(ValueError, match="spec: expected at least one layer"):
        nn.Network([], {})
    with pytest.raises(ValueError, match="spec: expected a list"):
        nn.Network({"type": "input"}, {})
    with pytest.raises(ValueError, match="weights: expected a dict"):
        nn.Network([X, {"type": "relu", "inputs": ["x"], "output": "y"}], [1, 2])
    with pytest.raises(ValueError, match=r"spec\[1\] \(film\): inputs: FiLM parameters 'x' must have width 2\*4 = 8"):
        nn.Network([X, {"type": "film", "inputs": ["x", "x"], "output": "y"}], {})
    with pytest.raises(ValueError, match=r"spec\[2\] \(add\): inputs: expected equal widths"):
        nn.Network([X, {"type": "input", "output": "cond", "dim": 2}, {"type": "add", "inputs": ["x", "cond"], "output": "y"}], {})
    with pytest.raises(ValueError, match=r"time_embedding\): dim: expected an even number"):
        nn.Network([X, {"type": "input", "output": "t"}, {"type": "time_embedding", "inputs": ["t"], "output": "e", "dim": 7},
                    {"type": "concat", "inputs": ["x", "e"], "output": "y"}], {})
    with pytest.raises(ValueError, match=r"expected a width-1 tensor"):
        nn.Network([X, {"type": "time_embedding", "inputs": ["x"], "output": "y", "dim": 8}], {})
    with pytest.raises(ValueError, match=r"'eps' must be finite"):
        nn.Network([X, {"type": "layer_norm", "inputs": ["x"], "output": "y", "dim": 4, "eps": float("nan"), "affine": False}], {})
    with pytest.raises(ValueError, match=r"name: expected an identifier"):
        nn.Network([X, {"type": "layer_norm", "name": "a.b", "inputs": ["x"], "output": "y", "dim": 4}],
                   {"a.b.weight": np.ones(4), "a.b.bias": np.zeros(4)})
    with pytest.raises(ValueError, match=r"name: 'fc' is used by another layer"):
        nn.Network([X, lin("fc", "x", 4, 4), {**lin("fc", "fc", 4, 4), "output": "y"}],
                   {"fc.weight": np.eye(4), "fc.bias": np.zeros(4)})
    with pytest.raises(ValueError, match="cannot be an input layer"):
        nn.Network([X], {})


# ---------------------------------------------------------------------- immutability, files
def test_spec_and_weights_are_copies(rng):
    spec, w = base()
    net = nn.Network(spec, w)
    w["fc.weight"][:] = 5.0
    spec[1]["out_features"] = 7
    s = net.spec
    s[1]["out_features"] = 9
    assert net.spec[1]["out_features"] == 2
    assert np.all(net.weights["fc.weight"] == 1.0)
    with pytest.raises(ValueError):
        net.weights["fc.weight"][0, 0] = 3.0  # read-only
    assert net.spec[1] == {**lin("fc", "x", 3, 2)}


def test_save_load_round_trip(tmp_path, rng):
    spec = nn.make_denoiser_spec(10, cond_dim=6, hidden=32, depth=2, film=True, activation="gelu")
    net = nn.Network(spec, randomize_norms(nn.init_weights(spec, 9), rng))
    path = tmp_path / "policy.weights"  # no .npz suffix: written exactly here
    net.save(path)
    assert sorted(os.listdir(tmp_path)) == ["policy.weights"]  # no temp file left
    back = nn.Network.load(path)
    assert back.spec == net.spec
    assert back.weights.keys() == net.weights.keys()
    assert all(np.array_equal(back.weights[k], net.weights[k]) for k in net.weights)
    x, t, cond = inputs(rng, net, 4)
    np.testing.assert_array_equal(back.forward(x, t, cond), net.forward(x, t, cond))
    net.save(path)  # overwrite in place
    assert nn.Network.load(str(path)).num_parameters == net.num_parameters
    with np.load(path, allow_pickle=False) as data:
        assert str(data["__format__"][()]) == nn.FILE_FORMAT
        assert json.loads(str(data["__spec__"][()])) == net.spec


def test_load_rejects_corrupt_and_foreign_files(tmp_path, rng):
    with pytest.raises(FileNotFoundError):
        nn.Network.load(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(rng.bytes(300))
    with pytest.raises(ValueError, match="not a readable energyaction.nn network file"):
        nn.Network.load(junk)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, a=np.zeros(3))
    with pytest.raises(ValueError, match="missing __format__"):
        nn.Network.load(foreign)
    npy = tmp_path / "arr.npy"
    np.save(npy, np.zeros(3))
    with pytest.raises(ValueError, match="not an .npz archive"):
        nn.Network.load(npy)
    spec, w = base()
    wrong = tmp_path / "wrong.npz"
    np.savez(wrong, __format__=np.array("other/9"), __spec__=np.array(json.dumps(spec)), **w)
    with pytest.raises(ValueError, match="format 'other/9'"):
        nn.Network.load(wrong)
    bad_spec = tmp_path / "bad.npz"
    np.savez(bad_spec, __format__=np.array(nn.FILE_FORMAT), __spec__=np.array("{not json"), **w)
    with pytest.raises(ValueError, match="not a readable"):
        nn.Network.load(bad_spec)
    bad_w = tmp_path / "bad_w.npz"
    np.savez(bad_w, __format__=np.array(nn.FILE_FORMAT), __spec__=np.array(json.dumps(spec)),
             **{"fc.weight": np.ones((2, 3)), "fc.bias": np.array([0.0, np.nan])})
    with pytest.raises(ValueError, match=r"invalid network: .*fc.bias.*finite"):
        nn.Network.load(bad_w)
    truncated = tmp_path / "trunc.npz"
    good = tmp_path / "good.npz"
    nn.Network(spec, w).save(good)
    truncated.write_bytes(good.read_bytes()[:-40])
    with pytest.raises(ValueError, match="not a readable"):
        nn.Network.load(truncated)


def test_package_imports_without_torch():
    env = dict(os.environ)
    code = ("import sys; sys.modules['torch'] = None\n"
            "import energyaction.nn as nn\n"
            "spec = nn.make_denoiser_spec(4, hidden=8, depth=2)\n"
            "print(nn.Network(spec, nn.init_weights(spec)).output_dim)\n"
            "try:\n    nn.TorchNetwork\nexcept ImportError:\n    print('no-torch')\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["4", "no-torch"]


# ---------------------------------------------------------------------- PyTorch twin
@pytest.mark.parametrize("act", ACTS)
@pytest.mark.parametrize("variant", range(len(DENOISER_VARIANTS)))
def test_torch_network_parity(act, variant, rng):
    torch = pytest.importorskip("torch")
    spec = nn.make_denoiser_spec(10, hidden=40, depth=3, activation=act, time_scale=30.0, **DENOISER_VARIANTS[variant])
    w = randomize_norms(nn.init_weights(spec, seed=variant + 10), rng)
    net = nn.Network(spec, w)
    tnet = nn.torch_network(spec, w)
    assert isinstance(tnet, torch.nn.Module) and isinstance(tnet, nn.TorchNetwork)
    x, t, cond = inputs(rng, net, 9)
    with torch.no_grad():
        got = tnet(torch.from_numpy(x), None if t is None else torch.from_numpy(t),
                   None if cond is None else torch.from_numpy(cond)).numpy()
    np.testing.assert_allclose(got, net.forward(x, t, cond), rtol=0, atol=1e-5)


def test_torch_network_handwritten_spec_and_gradient(rng):
    torch = pytest.importorskip("torch")
    w = randomize_norms(nn.init_weights(FILM_BLOCK_SPEC, seed=8), rng)
    net = nn.Network(FILM_BLOCK_SPEC, w)
    tnet = nn.torch_network(FILM_BLOCK_SPEC, w)
    x, t, cond = inputs(rng, net, 6)
    g = rng.standard_normal((6, 5)).astype(np.float32)
    xt = torch.from_numpy(x.copy()).requires_grad_(True)
    out = tnet(xt, torch.from_numpy(t), torch.from_numpy(cond))
    np.testing.assert_allclose(out.detach().numpy(), net.forward(x, t, cond), rtol=0, atol=1e-5)
    (out * torch.from_numpy(g)).sum().backward()
    np.testing.assert_allclose(net.input_vjp(x, t, cond, g), xt.grad.numpy(), rtol=1e-4, atol=1e-5)


def test_torch_export_round_trip(rng):
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    spec = nn.make_denoiser_spec(10, cond_dim=5, hidden=32, depth=2, film=True, activation="silu")
    tnet = nn.TorchNetwork(spec)  # PyTorch default init
    # One optimiser step so the exported values are trained ones, not an init we could predict.
    opt = torch.optim.SGD(tnet.parameters(), lr=0.1)
    xb, tb, cb = torch.randn(16, 10), torch.rand(16), torch.randn(16, 5)
    loss = (tnet(xb, tb, cb) ** 2).mean()
    loss.backward()
    opt.step()
    spec2, weights = tnet.export()
    assert spec2 == nn.Network(spec, nn.init_weights(spec)).spec
    assert all(v.dtype == np.float32 for v in weights.values())
    assert weights["b0_norm.weight"].shape == (32,)
    net = nn.Network(spec2, weights)
    x, t, cond = inputs(rng, net, 7)
    with torch.no_grad():
        ref = tnet(torch.from_numpy(x), torch.from_numpy(t), torch.from_numpy(cond)).numpy()
    np.testing.assert_allclose(net.forward(x, t, cond), ref, rtol=0, atol=1e-5)
    # Back into a fresh module: identical parameters.
    tnet2 = nn.torch_network(spec2, weights)
    for (k1, v1), (k2, v2) in zip(tnet.state_dict().items(), tnet2.state_dict().items()):
        assert k1 == k2 and torch.equal(v1, v2)
    # Validation of weights loaded into the module.
    bad = dict(weights)
    bad["in.weight"] = bad["in.weight"][:, :3]
    with pytest.raises(ValueError, match=r"weights\['in.weight'\]: expected shape \(32, 10\)"):
        tnet2.load_weights(bad)
    with pytest.raises(ValueError, match="cond: required"):
        tnet2(torch.zeros(2, 10), torch.zeros(2))
    with pytest.raises(ValueError, match="t: required"):
        tnet2(torch.zeros(2, 10), None, torch.zeros(2, 5))
    with pytest.raises(ValueError, match="unknown layer type"):
        nn.TorchNetwork([{"type": "input", "output": "x", "dim": 2}, {"type": "softmax", "inputs": ["x"], "output": "y"}])
