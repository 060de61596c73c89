"""ComposedField(parallel=...): the right arm on a helper thread, bit-identical to sequential,
exceptions (Python ones included) reaching the caller, Python fields running concurrently."""
import threading

import numpy as np
import pytest

from energyaction import denoise as D
from energyaction import nn
from energyaction.compose import ComposedField


def net(dim, cond_dim, seed):
    spec = nn.make_denoiser_spec(dim, cond_dim=cond_dim, hidden=48, depth=3, time_embed_dim=8, activation="mish")
    return nn.Network(spec, nn.init_weights(spec, seed=seed))


@pytest.fixture(scope="module")
def policies():
    return D.FlowPolicy(net(10, 6, 1)), D.FlowPolicy(net(10, 5, 2)), D.FlowPolicy(net(20, 0, 3))


class MeanArm:
    """Python arm (dim 2, cond_dim 0): v = m - x. The left one waits (up to 10 s) until the right
    one has started, so a call returns quickly only if both ran concurrently on two threads."""

    def __init__(self, m, meet, is_right, error=None):
        self.m, self.meet, self.is_right, self.error = np.asarray(m, float), meet, is_right, error
        self.dim, self.cond_dim = 2, 0
        self.threads = set()

    def evaluate(self, x, s, cond, use_condition):
        self.threads.add(threading.get_ident())
        if self.is_right:
            self.meet.set()
        else:
            assert self.meet.wait(10), "right arm never started concurrently"
        if self.error is not None:
            raise self.error
        v = self.m - x
        return x + (1 - s) * v, x - s * v, v


def test_parallel_is_bit_identical_to_sequential(policies, rng):
    left, right, prior = policies
    for kw in ({"prior": prior}, {"prior": prior, "w_left": 0.3, "w_right": 1.7}, {}, {"w_right": 0.5}):
        seq = ComposedField(left, right, parallel=False, **kw)
        par = ComposedField(left, right, parallel=True, **kw)
        assert not seq.parallel and par.parallel
        for batch in (1, 5, 40):
            x0, cond = rng.standard_normal((batch, 20)), rng.standard_normal((batch, 11))
            for use_condition in (True, False):
                a = D.sample_flow(seq, 5, x0=x0, cond=cond, use_condition=use_condition).samples
                b = D.sample_flow(par, 5, x0=x0, cond=cond, use_condition=use_condition).samples
                np.testing.assert_array_equal(a, b)
            for ea, eb in zip(seq.evaluate(x0, 0.4, cond), par.evaluate(x0, 0.4, cond)):
                np.testing.assert_array_equal(ea, eb)
        assert seq.helper_evaluations == 0


def test_default_and_toggle(policies, rng):
    left, right, prior = policies
    c = ComposedField(left, right, prior)
    assert c.parallel == ComposedField.default_parallel()
    x0, cond = rng.standard_normal((1, 20)), rng.standard_normal((1, 11))
    ref = D.sample_flow(c, 5, x0=x0, cond=cond).samples
    for on in (False, True, np.bool_(False)):
        c.parallel = on
        assert c.parallel == bool(on)
        np.testing.assert_array_equal(D.sample_flow(c, 5, x0=x0, cond=cond).samples, ref)


def test_python_fields_run_concurrently():
    meet = threading.Event()
    left, right = MeanArm([1.0, 2.0], meet, False), MeanArm([-1.0, 0.5], meet, True)
    c = ComposedField(left, right, parallel=True)
    x = np.array([[0.1, 0.2, 0.3, 0.4]])
    _, _, v = c.evaluate(x, 0.5)
    np.testing.assert_allclose(v, [[0.9, 1.8, -1.3, 0.1]])
    assert left.threads == {threading.get_ident()}
    assert right.threads and threading.get_ident() not in right.threads
    assert c.helper_evaluations == 1
    meet.set()  # from here on the arms need not meet
    seq = ComposedField(left, right, parallel=False)
    np.testing.assert_array_equal(D.sample_flow(c, 4, x0=x).samples, D.sample_flow(seq, 4, x0=x).samples)


@pytest.mark.parametrize("left_raises", [False, True])
def test_python_exception_on_the_helper_reaches_the_caller(left_raises):
    meet = threading.Event()
    left = MeanArm([1.0, 2.0], meet, False, KeyError("left broke") if left_raises else None)
    right = MeanArm([-1.0, 0.5], meet, True, ZeroDivisionError("right broke"))
    c = ComposedField(left, right, prior=D.GaussianField(np.zeros(4), np.eye(4)), parallel=True)
    # Both arms run to completion; the caller's (left) exception wins when both raise.
    with pytest.raises(KeyError if left_raises else ZeroDivisionError, match="left broke" if left_raises else "right broke"):
        c.evaluate(np.zeros((2, 4)), 0.3)
    assert threading.get_ident() not in right.threads
    meet.set()
    with pytest.raises(KeyError if left_raises else ZeroDivisionError):
        D.sample_flow(c, 3, batch_size=2)


def test_same_object_for_both_arms(policies, rng):
    left, _, prior = policies
    x0, cond = rng.standard_normal((2, 20)), rng.standard_normal((2, 12))
    same = ComposedField(left, left, prior, w_left=0.5, parallel=True)
    twin = ComposedField(left, D.FlowPolicy(left.network), prior, w_left=0.5, parallel=True)
    a = D.sample_flow(same, 5, x0=x0, cond=cond).samples
    np.testing.assert_allclose(a, D.sample_flow(twin, 5, x0=x0, cond=cond).samples, atol=1e-6)
    assert same.helper_evaluations == 0  # same object: sequential

    meet = threading.Event()
    meet.set()
    arm = MeanArm([1.0, 2.0], meet, False)
    c = ComposedField(arm, arm, parallel=True)
    _, _, v = c.evaluate(np.zeros((1, 4)), 0.5)
    np.testing.assert_allclose(v, [[1.0, 2.0, 1.0, 2.0]])
    assert c.helper_evaluations == 0 and arm.threads == {threading.get_ident()}


def test_parallel_validation(policies):
    left, right, _ = policies
    for bad in ("yes", 1, 0.0):
        with pytest.raises(ValueError, match="^parallel"):
            ComposedField(left, right, parallel=bad)
    c = ComposedField(left, right)
    with pytest.raises(ValueError, match="^parallel"):
        c.parallel = "off"


def test_setters_do_not_deadlock_with_a_python_arm_waiting_for_the_gil():
    entered, gate = threading.Event(), threading.Event()

    class SlowArm(MeanArm):
        def evaluate(self, x, s, cond, use_condition):
            entered.set()
            assert gate.wait(10)
            return super().evaluate(x, s, cond, use_condition)

    meet = threading.Event()
    meet.set()
    c = ComposedField(SlowArm([1.0, 2.0], meet, False), MeanArm([0.0, 0.0], meet, True), parallel=True)
    worker = threading.Thread(target=c.evaluate, args=(np.zeros((1, 4)), 0.5))
    worker.start()
    assert entered.wait(10)
    # The evaluation holds the field's lock; these calls wait for it without holding the GIL, so the
    # timer thread can still open the gate.
    threading.Timer(0.2, gate.set).start()
    c.set_weights(1.0, 2.0)
    c.parallel = True
    assert c.parallel and c.helper_evaluations == 1 and c.weights == (1.0, 2.0)
    worker.join(10)
    assert not worker.is_alive()


def test_staged_prior_splits_the_prior_network_and_stays_bit_identical(rng):
    """A FlowPolicy prior is evaluated in two stages (issue 16): its first ops on the calling thread
    with the left arm, the rest on the helper after the right arm. The split balances the weights
    the two threads read, and results equal the sequential evaluation exactly."""
    def mlp(dim, cond_dim, seed, hidden):
        spec = nn.make_denoiser_spec(dim, cond_dim=cond_dim, hidden=hidden, depth=4, time_embed_dim=8)
        return nn.Network(spec, nn.init_weights(spec, seed=seed))

    left, right = D.FlowPolicy(mlp(10, 6, 1, 64)), D.FlowPolicy(mlp(10, 5, 2, 64))
    prior = D.FlowPolicy(mlp(20, 0, 3, 64))
    par = ComposedField(left, right, prior, parallel=True)
    seq = ComposedField(left, right, prior, parallel=False)
    ops = len([L for L in prior.network.spec if L["type"] != "input"])
    # Equal arms: the prior's weights are split in about half (after its second linear layer).
    assert 0 < par.split_op < ops and par.split_op == seq.split_op
    assert ComposedField(left, right).split_op == -1  # default prior: nothing to split
    assert ComposedField(left, right, D.GaussianField(np.zeros(20), np.eye(20))).split_op == -1
    for batch in (1, 3, 8, 17, 40):
        x0, cond = rng.standard_normal((batch, 20)), rng.standard_normal((batch, 11))
        a = D.sample_flow(seq, 5, x0=x0, cond=cond).samples
        b = D.sample_flow(par, 5, x0=x0, cond=cond).samples
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, D.sample_flow(ComposedField(left, right, prior, parallel=True), 5,
                                                       x0=x0, cond=cond).samples)


def test_guided_field_splits_its_ik_over_the_composed_helper_bit_identically(policies, rng):
    """GuidedField runs half of the coordination energy's IK solves as a side task on the composed
    field's helper thread (Field.fork_join): bit-identical samples. (That the side tasks reach the
    helper is checked in C++, tests/cpp/test_energy_guidance.cpp: here the back-off may keep them
    on the caller when the other core is busy.)"""
    from energyaction import energy, kinematics

    left, right, prior = policies
    hands = energy.CoordinationParams(d_joint=2.0, ee_mode="hand_capsules")   # joint term (IK gradient) active
    coord = energy.CoordinationEnergy(hands)
    gamma = energy.GammaSchedule(gamma_max=0.5, fixed_weights=(0, 0, 0, 0, 10.0, 0))
    home = np.concatenate([kinematics.panda("left").forward(kinematics.HOME_Q)[:3, 3], [1, 0, 0, 0, 1]])
    history = np.tile(np.concatenate([home, home * [1, -1, 1, 1, 1, 1, 1, 1]]), 3)
    joints = np.tile(kinematics.HOME_Q, 2)
    inputs = {batch: (rng.standard_normal((batch, 20)),
                      energy.guided_condition(rng.standard_normal((batch, 11)), history, joints))
              for batch in (1, 3, 16)}
    samples, helped = {}, {}
    for parallel in (False, True):
        composed = ComposedField(left, right, prior, parallel=parallel)
        guided = energy.GuidedField(composed, coord, gamma=gamma)
        for batch, (x0, cond) in inputs.items():
            before = composed.helper_evaluations
            samples[parallel, batch] = D.sample_flow(guided, 5, x0=x0, cond=cond).samples
            helped[parallel, batch] = composed.helper_evaluations - before
    for batch in inputs:
        np.testing.assert_array_equal(samples[False, batch], samples[True, batch])
        assert helped[False, batch] == 0
        # 5 Euler steps: at most 5 right-arm evaluations plus the IK halves of the 4 guided steps
        # (gamma(0) = 0), fewer where the back-off ran them here
        assert 0 <= helped[True, batch] <= 9, helped
    composed = ComposedField(left, right, prior, parallel=True)
    serial_ik = energy.GuidedField(composed, coord, gamma=gamma, split_ik=False)
    assert not serial_ik.split_ik and energy.GuidedField(composed, coord).split_ik
    x0, cond = inputs[3]
    before = composed.helper_evaluations
    np.testing.assert_array_equal(D.sample_flow(serial_ik, 5, x0=x0, cond=cond).samples, samples[False, 3])
    assert composed.helper_evaluations - before <= 5          # right-arm evaluations only
    with pytest.raises(ValueError, match=r"^split_ik: expected a bool"):
        energy.GuidedField(composed, coord, split_ik="yes")
