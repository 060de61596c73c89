"""Hypothesis fuzz targets over the bindings and the file readers (issue 11, fuzz tier).

Contract checked: every call either works (finite results) or raises ValueError (FileFormatError
included) / OSError; nothing else, never a crash. ``test_fuzz.py`` runs each target in its own
subprocess so a segfault fails that test instead of the run. Budget: ``FUZZ_EXAMPLES`` examples
per target (default 40), deadline 5 s per example, derandomized (seeded) for reproducible CI.
"""
import os
import shutil
import tempfile

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import energyaction
from energyaction import denoise, energy, kinematics, nn, sim

EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "40"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=5000, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))
ALLOWED = (ValueError, OSError)

ints = st.one_of(st.integers(-3, 40), st.sampled_from([0, 2 ** 31 - 1, 2 ** 31, 2 ** 63, -2 ** 31, 10 ** 6]))
floats = st.one_of(st.floats(-10, 10), st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -0.0]))
scalars = st.one_of(ints, floats, st.just(None), st.just("x"), st.just(1j), st.just(True))


def arrays(max_side=5):
    shapes = st.lists(st.integers(0, max_side), min_size=0, max_size=3)
    dtypes = st.sampled_from(["float64", "float32", "int64", "complex128", "bool", "U1", "object"])

    def build(shape, dtype, fill):
        if dtype == "U1":
            fill = "a"
        elif dtype in ("int64", "bool") and not np.isfinite(fill):
            fill = 3
        return np.full(shape, fill, dtype=object).astype(dtype)
    return st.builds(build, shapes, dtypes, st.sampled_from([0.5, np.nan, np.inf, 3.0, -1.0]))


def call(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except ALLOWED:
        return None


_SPEC = nn.make_denoiser_spec(4, cond_dim=3, hidden=8, depth=1)
_FIELD = denoise.FlowPolicy(nn.Network(_SPEC, nn.init_weights(_SPEC, seed=0)))


@SETTINGS
@given(num_steps=ints, batch=st.one_of(st.none(), ints), seed=ints, cond=st.one_of(st.none(), arrays()),
       x0=st.one_of(st.none(), arrays()), sampler=st.sampled_from(["flow", "midpoint", "ddim"]))
def test_samplers(num_steps, batch, seed, cond, x0, sampler):
    kw = dict(cond=cond, x0=x0, batch_size=batch, seed=seed)
    if sampler == "flow":
        r = call(denoise.sample_flow, _FIELD, num_steps, **kw)
    elif sampler == "midpoint":
        r = call(denoise.sample_flow_midpoint, _FIELD, num_steps, **kw)
    else:
        r = call(denoise.sample_ddim, _FIELD, denoise.DiffusionSchedule(50), num_steps, **kw)
    if r is not None:
        assert np.all(np.isfinite(r.samples))


_CHAIN = kinematics.panda("left")


@SETTINGS
@given(q=arrays(8), point=arrays(4), link=st.one_of(ints, st.just("panda_hand"), st.just("nope")),
       seed=scalars, iters=scalars, damping=scalars)
def test_kinematics(q, point, link, seed, iters, damping):
    call(_CHAIN.forward, q)
    call(_CHAIN.jacobian, q)
    j = call(_CHAIN.point_jacobian, q, link, point)
    if j is not None:
        assert np.all(np.isfinite(j))
    target = _CHAIN.forward(kinematics.HOME_Q)
    r = call(_CHAIN.ik, target, kinematics.HOME_Q, seed=seed, max_iterations=iters, damping=damping)
    if r is not None:
        assert np.all(np.isfinite(r.q))


_ARM_SPEC = nn.make_denoiser_spec(10, cond_dim=4, hidden=8, depth=1)
_ARM = lambda s: denoise.FlowPolicy(nn.Network(_ARM_SPEC, nn.init_weights(_ARM_SPEC, seed=s)))  # noqa: E731
_TOTAL = energy.TotalEnergy(energy.CompositionalEnergy(_ARM(1), _ARM(2)),
                            energy.CoordinationEnergy(energy.CoordinationParams()))


@SETTINGS
@given(x=arrays(21), cond=arrays(_TOTAL.cond_dim + 1), k_max=ints, tau=floats)
def test_energy(x, cond, k_max, tau):
    r = call(_TOTAL.evaluate, x, cond)
    if r is not None:
        assert np.all(np.isfinite(np.asarray(r.total)))
    call(energy.adaptive_step_count, 3.0, tau_low=tau, tau_high=10.0, k_max=k_max)


@SETTINGS
@given(size=arrays(4), mass=scalars, position=arrays(4), steps=st.integers(0, 5))
def test_scene(size, mass, position, steps):
    s = sim.Scene()
    b = call(s.add_box, size=size, mass=mass, position=position)
    for _ in range(steps):
        s.step()
    if b is not None:
        assert np.all(np.isfinite(s.base_pose(b))) if hasattr(s, "base_pose") else True


_URDF = """<robot name="r"><link name="base"/><link name="arm"><inertial><origin xyz="{0} 0 0" rpy="0 0 0"/>
<mass value="{1}"/><inertia ixx="{2}" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
<collision><geometry><box size="{3} 0.1 0.1"/></geometry></collision>
<visual><geometry><cylinder radius="{4}" length="{5}"/></geometry></visual></link>
<joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 {6}"/>
<limit lower="-1" upper="{7}" effort="10" velocity="1"/></joint></robot>"""
_TOKENS = st.sampled_from(["1", "0.1", "0", "-1", "nan", "inf", "-inf", "1e400", "", "abc", "1 2", "0x10", "1e-300"])


@SETTINGS
@given(values=st.lists(_TOKENS, min_size=8, max_size=8))
def test_urdf_reader(values):
    d = tempfile.mkdtemp()
    try:
        path = os.path.join(d, "r.urdf")
        with open(path, "w") as f:
            f.write(_URDF.format(*values))
        s = sim.Scene()
        b = call(s.load_urdf, path, fixed_base=True)
        c = call(kinematics.Chain.from_urdf, path, "base", "arm")
        if b is not None:
            for _ in range(20):
                s.step()
            assert np.all(np.isfinite(s.joint_positions(b)))
        if c is not None:
            assert np.all(np.isfinite(c.forward(np.zeros(c.num_joints))))
    finally:
        shutil.rmtree(d)


def _demo_file(path):
    from energyaction.data import DemoWriter, Episode, keypose_history
    rng = np.random.default_rng(0)
    a = rng.standard_normal((4, 16))
    ep = Episode(obs={"object_slots": rng.standard_normal((4, 3, 5)).astype(np.float32)}, actions=a,
                 history=keypose_history(np.zeros(16), a), task="push_button", seed=0, arm="left")
    with DemoWriter(path) as w:
        w.add(ep)
        w.add(ep)


_DEMO_DIR = tempfile.mkdtemp()
_DEMO = os.path.join(_DEMO_DIR, "d.h5")
_demo_file(_DEMO)
_DEMO_BYTES = open(_DEMO, "rb").read()


def _read(path):
    from energyaction.data import DemoReader
    with DemoReader(path) as r:
        return [(e.actions, e.history, e.obs["object_slots"], e.task, e.seed) for e in r.episodes()]


_ORIGINAL = _read(_DEMO)


@SETTINGS
@given(offset=st.integers(0, len(_DEMO_BYTES) - 1), data=st.binary(min_size=1, max_size=32),
       truncate=st.booleans())
def test_demo_reader(offset, data, truncate):
    raw = bytearray(_DEMO_BYTES)
    raw[offset:offset + len(data)] = data
    if truncate:
        raw = raw[:offset + 1]
    path = os.path.join(_DEMO_DIR, "bad.h5")
    with open(path, "wb") as f:
        f.write(bytes(raw))
    try:
        got = _read(path)
    except energyaction.FileFormatError as e:
        assert "bad.h5" in str(e)
        return
    for (a, h, o, t, s), (a2, h2, o2, t2, s2) in zip(_ORIGINAL, got):
        assert np.array_equal(a, a2) and np.array_equal(h, h2) and np.array_equal(o, o2) and (t, s) == (t2, s2)


def _checkpoint_bytes():
    import torch
    from energyaction.checkpoint import save_checkpoint
    path = os.path.join(_DEMO_DIR, "c.pt")
    save_checkpoint(path, kind="policy", step=1, config={"a": [1, 2]},
                    model={"w": torch.arange(256, dtype=torch.float32)}, extra={"final_loss": 0.5})
    return open(path, "rb").read()


_CK_BYTES = _checkpoint_bytes()


@SETTINGS
@given(offset=st.integers(0, len(_CK_BYTES) - 1), data=st.binary(min_size=1, max_size=32))
def test_checkpoint_reader(offset, data):
    import torch
    from energyaction.checkpoint import CheckpointError, load_checkpoint
    raw = bytearray(_CK_BYTES)
    raw[offset:offset + len(data)] = data
    path = os.path.join(_DEMO_DIR, "bad.pt")
    with open(path, "wb") as f:
        f.write(bytes(raw))
    try:
        ck = load_checkpoint(path)
    except CheckpointError as e:
        assert "bad.pt" in str(e)
        return
    assert torch.equal(ck["model"]["w"], torch.arange(256, dtype=torch.float32))
