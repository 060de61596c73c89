"""energyaction.energy: coordination terms and gradients, E_comp, E_total, guidance (Python surface)."""
import numpy as np
import pytest

import energyaction.denoise as dn
from energyaction import action, compose, energy, kinematics, nn

DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # xyzw: pi about x, TCP pointing down


def keypose(p, g=1.0):
    return np.concatenate([p, DOWN, [g]])


def bimanual(pl, pr):
    return np.concatenate([keypose(np.asarray(pl, float)), keypose(np.asarray(pr, float))])


@pytest.fixture(scope="module")
def chains():
    return kinematics.panda("left"), kinematics.panda("right")


@pytest.fixture(scope="module")
def coord(chains):
    return energy.CoordinationEnergy(left_chain=chains[0], right_chain=chains[1])


def scene(chains, tl, tr, step_l, step_r):
    """Target action, history moving by step_l / step_r per keypose, joints = IK of a_{t-1}."""
    tl, tr, step_l, step_r = map(lambda v: np.asarray(v, float), (tl, tr, step_l, step_r))
    target = bimanual(tl, tr)
    past = np.stack([bimanual(tl - k * step_l, tr - k * step_r) for k in (3, 2, 1)])
    history = energy.pad_history(past)
    joints = []
    for arm, chain in zip((0, 1), chains):
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = past[-1, 8 * arm:8 * arm + 3]
        r = chain.ik(T, kinematics.HOME_Q, rest_pose=kinematics.HOME_Q)
        assert r.converged
        joints.append(r.q)
    return target, history, np.concatenate(joints)


def test_constants_and_history_padding():
    assert energy.TERM_NAMES == ("velocity", "acceleration", "jerk", "sync", "ee", "joint")
    assert (energy.HISTORY_DIM, energy.JOINTS_DIM, energy.CONTEXT_DIM) == (48, 14, 62)
    a0, a1 = np.full(16, 1.0), np.full(16, 2.0)
    np.testing.assert_array_equal(energy.pad_history(a0[None]), np.tile(a0, 3))
    np.testing.assert_array_equal(energy.pad_history(np.stack([a0, a1])), np.concatenate([a0, a0, a1]))
    h = energy.pad_history(np.stack([a0, a1, a0, a1]))
    np.testing.assert_array_equal(h, np.concatenate([a1, a0, a1]))
    cond = energy.guided_condition(np.zeros((3, 4)), h, np.zeros(14))
    assert cond.shape == (3, 66)
    parts = energy.split_condition(cond, 4)
    np.testing.assert_array_equal(parts["history"][2], h)


def test_values_and_uniform_weights(coord, chains):
    a, h, j = scene(chains, [0.5, 0.05, 0.3], [0.5, -0.05, 0.3], [0, -0.05, 0], [0, 0.05, 0])
    r = coord.evaluate(a, h, j, gradient="per_term")
    assert r.terms.shape == (1, 6) and r.term_grads.shape == (1, 6, 16)
    np.testing.assert_allclose(r.weights, 1 / 6)
    np.testing.assert_allclose(r.term("velocity"), 2 * 0.05 ** 2, rtol=1e-12)
    np.testing.assert_allclose(r.term("ee"), (0.15 - 0.1) ** 2, rtol=1e-6)
    assert r.term("sync")[0] > 3.5  # opposite directions
    np.testing.assert_allclose(r.energy, r.terms.sum(axis=1) / 6, rtol=1e-12)
    np.testing.assert_allclose(r.grad, np.einsum("bk,bkj->bj", r.weights, r.term_grads), atol=1e-12)
    assert r.ik_converged.all() and r.link_distance is None


@pytest.mark.parametrize("scale", [0.0, 1e-6, 1e-3, 0.05])
def test_gradients_match_central_differences_including_zero_velocity(chains, rng, scale):
    params = energy.CoordinationParams(d_joint=2.0)  # joint term active
    E = energy.CoordinationEnergy(params, left_chain=chains[0], right_chain=chains[1])
    a, h, _ = scene(chains, [0.5, 0.1, 0.3], [0.55, -0.02, 0.35], [0.02, -0.03, 0.0], [0.0, 0.04, 0.01])
    # history's last pose = candidate + small velocity of size `scale` (zero included)
    h = h.copy()
    h[32:48] = a
    h[32:35] += scale * rng.normal(size=3)
    h[40:43] += scale * rng.normal(size=3)
    # current joints = the candidate's own IK solution (the branch the gradient follows)
    j = E.evaluate(a, h, np.concatenate([kinematics.HOME_Q, kinematics.HOME_Q])).joints[0]
    r = E.evaluate(a, h, j, gradient="per_term")
    assert np.all(np.isfinite(r.term_grads))
    assert r.term("joint")[0] > 0
    step = 1e-5  # >> IK tolerance / step; << sync_eps (the smooth norm's curvature scale)
    for k in list(range(7)) + list(range(8, 15)):
        e = np.zeros(16)
        e[k] = step
        fp = E.evaluate(a + e, h, j, gradient="none").terms[0]
        fm = E.evaluate(a - e, h, j, gradient="none").terms[0]
        fd = (fp - fm) / (2 * step)
        np.testing.assert_allclose(r.term_grads[0, :, k], fd, rtol=2e-4, atol=2e-4, err_msg=f"coordinate {k}")


def test_link_distance_mode_and_weight_network(chains):
    a, h, j = scene(chains, [0.5, 0.03, 0.3], [0.52, -0.03, 0.33], [0, -0.05, 0], [0, 0.05, 0])
    E = energy.CoordinationEnergy(energy.CoordinationParams(joint_mode="link_distance", d_link=0.2),
                                  left_chain=chains[0], right_chain=chains[1])
    r = E.evaluate(a, h, j)
    assert r.link_distance.shape == (1,) and r.link_distance[0] < 0.2
    assert r.term("joint")[0] == pytest.approx((0.2 - r.link_distance[0]) ** 2)
    spec = nn.make_denoiser_spec(22, 0, hidden=16, depth=2, time_embed_dim=0, output_dim=6)
    net = nn.Network(spec, nn.init_weights(spec, seed=1))
    Ew = energy.CoordinationEnergy(energy.CoordinationParams(temperature=0.1), left_chain=chains[0],
                                   right_chain=chains[1], weight_network=net)
    w = Ew.weights(np.stack([a, a + 0.1]), h)
    assert w.shape == (2, 6)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    assert np.ptp(w[0]) > 1e-3
    bad = nn.Network(nn.make_denoiser_spec(21, 0, hidden=8, depth=2, time_embed_dim=0, output_dim=6),
                     nn.init_weights(nn.make_denoiser_spec(21, 0, hidden=8, depth=2, time_embed_dim=0, output_dim=6)))
    with pytest.raises(ValueError, match=r"^weight_network: expected input_dim 22"):
        energy.CoordinationEnergy(left_chain=chains[0], right_chain=chains[1], weight_network=bad)


def test_no_nan_for_adversarial_inputs(coord, rng):
    B = 30
    a = rng.normal(size=(B, 16)) * 0.5
    a[::3, 8:11] = a[::3, 0:3]                      # coincident arms
    h = rng.normal(size=(B, 48)) * 0.5
    h[::2, 32:48] = a[::2]                           # zero velocity
    h[::5] = np.tile(a[::5], 3)                      # identical history
    j = rng.normal(size=(B, 14))
    j[::4, 7:] = j[::4, :7]                          # identical joints
    a[-1, :3] = [50.0, 50.0, 50.0]                   # unreachable
    r = coord.evaluate(a, h, j, gradient="per_term")
    for name in ("energy", "terms", "grad", "term_grads", "joints", "ik_error"):
        assert np.all(np.isfinite(getattr(r, name))), name
    assert not r.ik_converged[-1, 0]


def test_bad_arguments_raise_value_error(coord, chains):
    with pytest.raises(ValueError, match=r"^action: expected shape"):
        coord.evaluate(np.zeros((2, 15)), np.zeros(48), np.zeros(14))
    with pytest.raises(ValueError, match=r"^history: expected 2 or 1 rows"):
        coord.evaluate(np.zeros((2, 16)), np.zeros((3, 48)), np.zeros(14))
    with pytest.raises(ValueError, match=r"^joints: expected finite"):
        coord.evaluate(np.zeros((1, 16)), np.zeros(48), np.full(14, np.inf))
    with pytest.raises(ValueError, match=r"^action: quaternion of row 0"):
        coord.evaluate(np.zeros((1, 16)), np.zeros(48), np.zeros(14))
    with pytest.raises(ValueError, match=r"^gradient:"):
        coord.evaluate(bimanual([0.5, 0.1, 0.3], [0.5, -0.1, 0.3]), np.zeros(48), np.zeros(14), gradient="all")
    with pytest.raises(ValueError, match=r"^d_ee:"):
        energy.CoordinationParams(d_ee=-1.0)
    with pytest.raises(ValueError, match=r"^joint_mode:"):
        energy.CoordinationParams(joint_mode="cartesian")
    with pytest.raises(ValueError, match=r"^left_chain:"):
        energy.CoordinationEnergy(left_chain="panda", right_chain=chains[1])


def gaussian_arm(codec_arm, p, sigma=0.05):
    mean = codec_arm.encode(keypose(np.asarray(p, float)))
    return dn.GaussianField(mean, sigma ** 2 * np.eye(10))


def test_compositional_energy_is_the_flow_matching_loss(rng):
    codec = action.BimanualCodec()
    left = gaussian_arm(codec.left, [0.5, 0.1, 0.3])
    right = gaussian_arm(codec.right, [0.5, -0.1, 0.3])
    Ec = energy.CompositionalEnergy(left, right, probe_times=(0.25, 0.5, 0.75), seed=3)
    assert Ec.probe_noise.shape == (3, 20) and Ec.cond_dim == 0
    x1 = rng.normal(size=(4, 20)) * 0.3
    expected = np.zeros((4, 2))
    for arm, field in enumerate((left, right)):
        for m, s in enumerate(Ec.probe_times):
            eps = Ec.probe_noise[m, 10 * arm:10 * arm + 10]
            xa = x1[:, 10 * arm:10 * arm + 10]
            _, _, v = field.evaluate((1 - s) * eps + s * xa, s)
            expected[:, arm] += np.sum((v - (xa - eps)) ** 2, axis=1) / 3
    np.testing.assert_allclose(Ec.evaluate_per_arm(x1), expected, rtol=1e-12)
    np.testing.assert_array_equal(Ec.evaluate(x1), energy.CompositionalEnergy(left, right, (0.25, 0.5, 0.75), 3).evaluate(x1))
    with pytest.raises(ValueError, match=r"^probe_times:"):
        energy.CompositionalEnergy(left, right, probe_times=(0.5, 1.0))


def test_total_energy_and_guided_field(chains):
    codec = action.BimanualCodec()
    left = gaussian_arm(codec.left, [0.5, 0.02, 0.3])
    right = gaussian_arm(codec.right, [0.5, -0.02, 0.3])
    comp = compose.ComposedField(left, right)
    _, h, j = scene(chains, [0.5, 0.02, 0.3], [0.5, -0.02, 0.3], [0, -0.05, 0], [0, 0.05, 0])
    coord = energy.CoordinationEnergy(left_chain=chains[0], right_chain=chains[1])
    total = energy.TotalEnergy(energy.CompositionalEnergy(left, right), coord, codec)
    cond = energy.guided_condition(np.zeros((1, 0)), h, j)
    assert total.cond_dim == 62
    x0 = dn.standard_normal(16, 20, seed=4)
    plain = dn.sample_flow(comp, 5, x0=x0)
    e_plain = total.evaluate(plain.samples, cond)
    np.testing.assert_allclose(e_plain.total, e_plain.comp + e_plain.coord)
    # gamma = 0: bit-for-bit composition
    g0 = energy.GuidedField(comp, coord, codec, energy.GammaSchedule(gamma_max=0.0))
    assert g0.cond_dim == 62
    np.testing.assert_array_equal(dn.sample_flow(g0, 5, x0=x0, cond=cond[0]).samples, plain.samples)
    # default guidance lowers E_coord (colliding, unsynchronised arms)
    g = energy.GuidedField(comp, coord)
    guided = dn.sample_flow(g, 5, x0=x0, cond=cond[0])
    e_guided = total.evaluate(guided.samples, cond)
    assert e_guided.coord.mean() < e_plain.coord.mean()
    assert e_guided.terms[:, 4].mean() < e_plain.terms[:, 4].mean()
    sched = energy.GammaSchedule()
    assert sched(0.0) == 0.0 and sched(0.5) == pytest.approx(0.25) and sched(1.0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"^s_end:"):
        energy.GammaSchedule(s_start=0.6, s_end=0.5)
    with pytest.raises(ValueError, match=r"^energy:"):
        energy.GuidedField(comp, "coord")
    with pytest.raises(ValueError, match=r"^cond:"):
        g.evaluate(x0, 0.5, np.zeros((16, 3)))


def test_energy_aware_samplers_live_on_the_energy_side_only():
    """Algorithms 1-2 need the total energy: energy.sample_adaptive & co., no second name in denoise."""
    for name in ("sample_adaptive", "sample_early_stop", "calibrate_thresholds", "adaptive_step_count"):
        assert callable(getattr(energy, name))
        assert not hasattr(dn, name), name


def test_hand_capsule_mode_sees_hand_clearance_not_tcp_distance(chains):
    E = energy.CoordinationEnergy(energy.CoordinationParams(ee_mode="hand_capsules", d_hand=0.03),
                                  left_chain=chains[0], right_chain=chains[1])
    h = np.tile(bimanual([0.5, 0.15, 0.3], [0.5, -0.15, 0.3]), 3)
    rows = np.stack([bimanual([0.5, d / 2, 0.3], [0.5, -d / 2, 0.3]) for d in (0.19, 0.22, 0.25)])
    r = E.evaluate(rows, h, np.zeros(14), gradient="per_term")
    # Parallel downward hands side by side: clearance = TCP distance - 0.2 m.
    np.testing.assert_allclose(r.hand_clearance, [-0.01, 0.02, 0.05], atol=1e-12)
    np.testing.assert_allclose(r.term("ee"), [0.04 ** 2, 0.01 ** 2, 0.0], atol=1e-15)
    # Descending E_ee moves the hands apart along y (left hand at +y).
    assert r.term_grads[0, 4, 1] < 0 < r.term_grads[0, 4, 9]
    np.testing.assert_allclose(energy.hand_clearance(rows), r.hand_clearance, atol=1e-15)
    with pytest.raises(ValueError, match=r"^action: quaternion of row 0"):
        energy.hand_clearance(np.zeros(16))
    with pytest.raises(ValueError, match=r"^params:"):
        energy.hand_clearance(rows, params={"d_hand": 0.1})
    paper = energy.CoordinationEnergy(left_chain=chains[0], right_chain=chains[1]).evaluate(rows, h, np.zeros(14))
    assert paper.hand_clearance is None and np.all(paper.term("ee") == 0.0)   # d_ee 0.15 < every TCP distance
    with pytest.raises(ValueError, match=r"^ee_mode:"):
        energy.CoordinationParams(ee_mode="tcp")
    with pytest.raises(ValueError, match=r"^d_hand:"):
        energy.CoordinationParams(d_hand=-0.1)


def test_gamma_schedule_fixed_weights_are_validated_and_kept():
    g = energy.GammaSchedule(gamma_max=0.03, fixed_weights=(0, 0, 0, 0, 1000.0, 0))
    assert g.fixed_weights == (0, 0, 0, 0, 1000.0, 0)
    assert energy.GammaSchedule().fixed_weights == (0.0,) * 6
    for bad in ((1, 2), (0, 0, 0, 0, -1.0, 0), (0, 0, 0, 0, np.nan, 0), "abcdef", 3.0):
        with pytest.raises(ValueError, match=r"^fixed_weights: expected 6 finite values >= 0"):
            energy.GammaSchedule(fixed_weights=bad)


def test_parameter_structs_are_the_bound_cpp_structs_with_value_semantics():
    """CoordinationParams / GammaSchedule are the C++ structs themselves (one source of fields, defaults
    and docs), with the value semantics of a dataclass: keyword or positional construction, a repr that
    round-trips, equality, pickling, replace, and errors naming the field."""
    import copy
    import pickle
    from energyaction import _core
    assert energy.CoordinationParams is _core.energy.CoordinationParams
    assert energy.GammaSchedule is _core.energy.GammaSchedule
    for cls, changes in ((energy.CoordinationParams, {"d_ee": 0.2, "joint_mode": "link_distance",
                                                      "ik_max_iterations": 7}),
                         (energy.GammaSchedule, {"gamma_max": 0.03, "max_norm": np.inf,
                                                 "fixed_weights": (0, 0, 0, 0, 2.0, 0)})):
        default, changed = cls(), cls(**changes)
        assert changed != default and changed == cls(**changes)
        assert set(cls.fields()) == set(default.to_dict()) and set(changes) <= set(cls.fields())
        for name, value in changes.items():
            assert getattr(changed, name) == (tuple(value) if isinstance(value, tuple) else value), name
            assert name in cls.__doc__ and getattr(cls, name).__doc__, name   # docs written once, in C++
        assert eval(repr(changed), {cls.__name__: cls, "inf": np.inf}) == changed
        assert pickle.loads(pickle.dumps(changed)) == changed and copy.deepcopy(changed) == changed
        assert default.replace(**changes) == changed and default == cls()     # replace copies
        first = cls.fields()[0]
        assert cls(getattr(changed, first)) == cls(**{first: getattr(changed, first)})
        with pytest.raises(TypeError, match="unexpected keyword argument 'nope'"):
            cls(nope=1)
        with pytest.raises(ValueError, match=rf"^{first}: expected a real number, got 'x'"):
            cls(**{first: "x"})
        with pytest.raises(ValueError, match=rf"^{first}: expected a finite number"):
            cls(**{first: np.nan})
    p = energy.CoordinationParams()
    with pytest.raises(ValueError, match=r"^d_ee: expected a finite value >= 0"):
        p.d_ee = -1.0
    assert p.d_ee == energy.CoordinationParams().d_ee                          # a failed assignment changes nothing
    p.d_ee = 0.4
    assert p.d_ee == 0.4 and p != energy.CoordinationParams()
    with pytest.raises(ValueError, match=r"^ik_max_iterations: expected an integer, got True"):
        energy.CoordinationParams(ik_max_iterations=True)
    with pytest.raises(AttributeError):
        energy.GammaSchedule().gamma_max = 2.0                                   # immutable, hashable
    assert hash(energy.GammaSchedule()) == hash(energy.GammaSchedule())
    assert energy.GammaSchedule(power=1.0)(0.5) == 0.5


def test_parameters_read_back_from_an_energy_or_a_scene_are_copies():
    """An energy and a scene are immutable: the parameters they return are copies."""
    from energyaction import sim
    coord = energy.CoordinationEnergy(energy.CoordinationParams(d_ee=0.2))
    p = coord.params
    p.d_ee = 0.5
    assert coord.params.d_ee == 0.2 and coord._c.params.d_ee == 0.2
    coord._c.params.d_ee = 0.7
    assert coord.params.d_ee == 0.2
    s = sim.Scene(time_step=1 / 480)
    s.options.time_step = 0.1
    assert s.options.time_step == pytest.approx(1 / 480) and s.time_step == pytest.approx(1 / 480)
