"""Policies: factory/config validation, training losses, and PyTorch ↔ C++ export parity for
every kind and role (max abs err <= 1e-5)."""
import numpy as np
import pytest
import torch

from energyaction import denoise
from energyaction import policies as P

KINDS = ["flow", "ddpm", "ddim"]
SMALL = {"network": {"hidden": 32, "depth": 2, "time_embed_dim": 16}}


def _randomize(policy, seed=0):
    """Perturb every parameter (LayerNorm/FiLM included) so parity is tested away from init."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(0.2 * torch.randn(p.shape, generator=g))
    return policy


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("role", ["unimanual", "prior", "joint"])
def test_export_parity(kind, role, rng):
    if role == "unimanual":
        pol = P.unimanual_policy(kind, cond_dim=7, **SMALL)
    elif role == "prior":
        pol = P.bimanual_prior(kind, **SMALL)
    else:
        pol = P.joint_policy(kind, cond_dim=14, **SMALL)
    _randomize(pol)
    field = pol.export()
    d, c = pol.config.dim, pol.config.cond_dim
    x = rng.normal(size=(6, d))
    cond = rng.normal(size=(6, c)) if c else np.zeros((6, 0))
    # raw network parity (float32 runtime)
    net = pol.export_network()
    t = rng.uniform(0, 1, size=6) * (99 if kind != "flow" else 1)
    with torch.no_grad():
        ref = pol(torch.as_tensor(x, dtype=torch.float32), torch.as_tensor(t, dtype=torch.float32),
                  torch.as_tensor(cond, dtype=torch.float32) if c else None).numpy()
    got = net.forward(x.astype(np.float32), t.astype(np.float32), cond.astype(np.float32) if c else None)
    assert np.max(np.abs(got - ref)) <= 1e-5
    # field parity in the common frame, conditioned and dropped, across s
    for s in (0.05, 0.3, 0.5, 0.8, 0.97):
        for use in ([True, False] if c else [False]):
            out = field.evaluate(x=x, s=s, cond=cond if use else None, use_condition=use)
            with torch.no_grad():
                x1, eps, v = pol.field(torch.as_tensor(x, dtype=torch.float32), s,
                                       torch.as_tensor(cond, dtype=torch.float32) if (c and use) else None)
            for name, a, b in zip(("x1_hat", "eps_hat", "v"), out, (x1, eps, v)):
                err = np.max(np.abs(np.asarray(a) - b.double().numpy()))
                assert err <= 1e-5 * max(1.0, np.max(np.abs(np.asarray(a)))), (kind, role, s, use, name, err)


@pytest.mark.parametrize("kind", ["ddpm", "ddim"])
def test_epsilon_policy_at_integer_levels_matches_native_epsilon(kind, rng):
    """At the FM time of an integer train level k, the C++ field's eps_hat is the network's
    epsilon on the VP input x_k (the level round-trips exactly)."""
    pol = _randomize(P.unimanual_policy(kind, cond_dim=5, **SMALL))
    field = pol.export()
    sched = pol.config.schedule()
    x_k = rng.normal(size=(4, 10))
    cond = rng.normal(size=(4, 5))
    for k in (3, 40, 77):
        s = sched.time_for_level(k)
        ab = sched.alpha_bars[k]
        x_s = x_k * (1 - s) / np.sqrt(1 - ab)
        _, eps_hat, _ = field.evaluate(x=x_s, s=s, cond=cond, use_condition=True)
        with torch.no_grad():
            eps = pol.predict_epsilon(torch.as_tensor(x_k, dtype=torch.float32), k,
                                      torch.as_tensor(cond, dtype=torch.float32)).numpy()
        assert np.max(np.abs(eps_hat - eps)) <= 1e-4


@pytest.mark.parametrize("kind", KINDS)
def test_default_samplers_and_config_round_trip(kind):
    pol = P.make_policy(kind, dim=10, cond_dim=3, **SMALL)
    name, steps = pol.default_sampler()
    assert (name, steps) == {"flow": ("flow", 5), "ddpm": ("ddpm", 100), "ddim": ("ddim", 50)}[kind]
    cfg = P.config_from_dict(pol.config.to_dict())
    assert cfg == pol.config and type(cfg) is type(pol.config)
    assert pol.config.cond_dropout == 0.1
    assert P.bimanual_prior(kind, **SMALL).config.cond_dropout == 0.0


def test_factory_and_config_errors():
    with pytest.raises(ValueError, match="kind"):
        P.make_policy("vae", dim=10)
    with pytest.raises(ValueError, match="cond_dropout"):
        P.make_policy("flow", dim=10, cond_dim=3, cond_dropout=1.5)
    with pytest.raises(ValueError, match="activation"):
        P.make_policy("flow", dim=10, network={"activation": "tanh"})
    with pytest.raises(ValueError, match="beta_schedule"):
        P.make_policy("ddpm", dim=10, beta_schedule="cosine")
    with pytest.raises(ValueError, match="sampler_steps"):
        P.make_policy("ddim", dim=10, num_train_steps=20, sampler_steps=50)
    with pytest.raises(ValueError, match="time_sampling"):
        P.make_policy("flow", dim=10, time_sampling="beta")
    with pytest.raises(ValueError, match="unexpected keyword"):
        P.make_policy("flow", dim=10, eta=0.5)
    pol = P.make_policy("flow", dim=10, cond_dim=3, **SMALL)
    with pytest.raises(ValueError, match="cond"):
        pol.loss(torch.zeros(4, 10), None, torch.Generator().manual_seed(0))


@pytest.mark.parametrize("kind", KINDS)
def test_condition_dropout_zeroes_about_ten_percent_of_rows(kind):
    pol = P.make_policy(kind, dim=10, cond_dim=4, **SMALL)
    g = torch.Generator().manual_seed(1)
    cond = torch.ones(20000, 4)
    dropped = pol.drop_condition(cond, 20000, g, "cpu")
    frac = float((dropped.abs().sum(1) == 0).float().mean())
    assert abs(frac - 0.1) < 0.01
    assert torch.all((dropped == 0) | (dropped == 1))


@pytest.mark.parametrize("kind", KINDS)
def test_training_reduces_loss_on_a_conditional_gaussian(kind, rng):
    """x1 = A c + small noise: after a short training the loss is well below the initial one."""
    from energyaction.train import TrainConfig, train_model
    pol = P.make_policy(kind, dim=10, cond_dim=3, **SMALL)
    c = rng.normal(size=(512, 3)).astype(np.float32)
    a = rng.normal(size=(3, 10)).astype(np.float32)
    x1 = (c @ a * 0.5 + 0.05 * rng.normal(size=(512, 10))).astype(np.float32)
    res = train_model(pol, {"x1": x1, "cond": c}, lambda m, b, g: m.loss(b["x1"], b["cond"], g),
                      TrainConfig(steps=300, batch_size=128, lr=3e-3, warmup=20, progress=False),
                      kind="policy", model_config={})
    assert np.mean(res.losses[-30:]) < 0.6 * np.mean(res.losses[:10])
