"""Episode videos with intermediate physics frames, the Gymnasium recording wrapper, the
decision inspector behind the viewer, and the viewer server (without a browser)."""
import os
import stat
import time
import urllib.request
import warnings

import numpy as np
import pytest

from energyaction import cli, envs, render, sim

needs_egl = pytest.mark.skipif(render.egl_unavailable_reason() is not None, reason="no EGL context")
TASK = "dual_push_buttons"


def _decode(path):
    import imageio.v3 as iio
    return np.stack(list(iio.imiter(path)))


def test_frame_callback_runs_between_physics_steps_and_changes_nothing():
    def run(callback):
        w = sim.DualPandaScene()
        if callback is not None:
            w.set_frame_callback(callback, every=4)
        target = w.keyposes() + np.r_[0.08, 0, -0.05, 0, 0, 0, 0, 0, 0, 0.05, -0.05, 0, 0, 0, 0, 0]
        r = w.execute_keyposes(target)
        return w, r

    times, poses = [], []
    holder = {}

    def cb(t):
        times.append(t)
        poses.append(holder["w"].left.keypose()[:3].copy() if "w" in holder else None)

    # the callback sees the scene mid-motion
    w = sim.DualPandaScene()
    holder["w"] = w
    w.set_frame_callback(cb, every=4)
    target = w.keyposes() + np.r_[0.08, 0, -0.05, 0, 0, 0, 0, 0, 0, 0.05, -0.05, 0, 0, 0, 0, 0]
    r = w.execute_keyposes(target)
    assert r.success
    dt = 4 * w.scene.time_step
    assert len(times) == pytest.approx(r.steps / 4 + 1, abs=1)
    assert np.allclose(np.diff(times), dt)
    xs = np.array([p[0] for p in poses])
    assert len(np.unique(np.round(xs, 4))) > 10          # intermediate poses, not only the keypose
    # reading the scene in the callback does not change the physics (bit for bit)
    w1, _ = run(None)
    w2, _ = run(lambda t: None)
    assert np.array_equal(w1.scene.state_vector(), w2.scene.state_vector())
    with pytest.raises(ValueError, match="every"):
        w.set_frame_callback(cb, every=0)
    with pytest.raises(ValueError, match="callback"):
        w.set_frame_callback(3)
    with pytest.raises(ValueError, match="on_record"):
        w.execute_keyposes(target, on_record=5)
    w.set_frame_callback(None)


def test_frame_callback_exception_ends_execution():
    w = sim.DualPandaScene()

    def boom(t):
        raise KeyError("stop")

    w.set_frame_callback(boom, every=2)
    with pytest.raises(KeyError):
        w.execute_keyposes(w.keyposes() + np.r_[0.05, np.zeros(15)])


@needs_egl
@pytest.mark.slow
def test_record_expert_episode_mp4_has_steady_intermediate_frames(tmp_path):
    from energyaction.viewer import record_episode
    out = tmp_path / "ep.mp4"
    old = os.umask(0o022)
    try:
        res = record_episode(TASK, out, method="expert", fps=20, seed=1, width=160, height=128, keep_frames=True)
    finally:
        os.umask(old)
    assert res.success and res.keyposes >= 2
    frames = _decode(out)
    assert frames.shape[1:] == (128, 160, 3)
    assert len(frames) == res.num_frames
    # steady rate: one frame per 1/fps of simulated time (+ the reset frame)
    assert abs(len(frames) - (res.duration * 20 + 1)) <= 2
    assert len(frames) > 4 * res.keyposes                # intermediate frames, not one per keypose
    diffs = [np.abs(frames[i + 1].astype(int) - frames[i]).mean() for i in range(len(frames) - 1)]
    assert np.mean(np.array(diffs) > 0.05) > 0.5         # the picture moves between most frames
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.5
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o644
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".tmp")]


@needs_egl
@pytest.mark.slow
def test_record_cli_gif_tiled(tmp_path, capsys):
    out = tmp_path / "ep.gif"
    assert cli.main(["record", "--task", TASK, "--out", str(out), "--camera", "tiled", "--fps", "5",
                     "--size", "64x48", "--seed", "2"]) == 0
    assert "wrote" in capsys.readouterr().out
    frames = _decode(out)
    n = len(render.STANDARD_CAMERAS)
    assert frames.shape[0] > 3
    assert frames.shape[1] % 48 == 0 and frames.shape[2] % 64 == 0
    assert (frames.shape[1] // 48) * (frames.shape[2] // 64) >= n


def test_record_bad_arguments(tmp_path):
    from energyaction.viewer import FrameRecorder, record_episode, write_video
    with pytest.raises(ValueError, match="out"):
        record_episode(TASK, tmp_path / "ep.avi")
    with pytest.raises(ValueError, match="task"):
        record_episode("no_such_task", tmp_path / "ep.mp4")
    with pytest.raises(ValueError, match="models"):
        record_episode(TASK, tmp_path / "ep.mp4", method="full")
    with pytest.raises(OSError, match="models"):
        record_episode(TASK, tmp_path / "ep.mp4", method="full", models=tmp_path / "missing")
    w = sim.DualPandaScene()
    with pytest.raises(ValueError, match="fps"):
        FrameRecorder(w, fps=0)
    with pytest.raises(ValueError, match="camera"):
        FrameRecorder(w, camera="nope")
    with pytest.raises(ValueError, match="width"):
        FrameRecorder(w, width=3)
    with pytest.raises(ValueError, match="frames"):
        write_video(tmp_path / "x.mp4", [], 10)
    assert cli.main(["record", "--task", TASK, "--out", str(tmp_path / "x.mp4"), "--method", "full"]) == 2


@needs_egl
@pytest.mark.slow
def test_record_episode_wrapper_is_gymnasium_and_writes_each_episode(tmp_path):
    import gymnasium as gym

    from energyaction.viewer import RecordEpisode
    env = RecordEpisode(envs.make_env(TASK), tmp_path, fps=10, width=64, height=64, name_prefix="t", video_format="gif")
    assert isinstance(env, gym.Wrapper) and env.render_mode == "rgb_array"
    for ep in range(2):
        obs, info = env.reset(seed=ep)
        assert env.observation_space.contains(obs)
        n = 0
        for step in env.unwrapped.task.expert():
            obs, r, term, trunc, info = env.step(step.action)
            n += 1
            if term or trunc:
                break
        assert env.render().shape == (64, 64, 3)
        assert len(env.frames) > 3 * n
    env.close()
    assert [p.name for p in env.videos] == ["t-episode-0.gif", "t-episode-1.gif"]
    assert all(p.exists() for p in env.videos)


# ---------------------------------------------------------------------------- decision inspector
@pytest.fixture(scope="module")
def session():
    from energyaction.viewer import EpisodeSession
    return EpisodeSession(TASK, models=None, seed=0)


def test_session_decision_views_for_every_sampler(session):
    from energyaction.energy import TERM_NAMES
    from energyaction.viewer import DecisionSettings
    base = DecisionSettings(candidates=4, resolution=9)
    seen = {}
    for sampler, steps in (("euler", 6), ("midpoint", 3), ("ddim", 8), ("ddpm", 8), ("adaptive", 5)):
        v = session.decide(DecisionSettings(**{**base.__dict__, "sampler": sampler, "steps": steps}))
        assert v.candidates.shape == (4, 16) and np.all(np.isfinite(v.candidates))
        assert v.x1_hat.shape[1] == 16 and len(v.x1_hat) >= 2 and np.all(np.isfinite(v.x1_hat))
        assert np.allclose(v.x1_hat[-1, :3], session.last_decision.states[-1, :3])
        assert set(v.energies) == {"total", "comp", "coord"}
        assert v.terms.shape == (6,) == v.weighted.shape
        assert np.allclose(v.weighted, v.weights * v.terms)
        assert v.landscape.total.shape == (9, 9)
        seen[sampler] = v.action
    assert len(TERM_NAMES) == 6
    assert not np.allclose(seen["euler"], seen["ddpm"])
    a = session.decide(base).action
    b = session.decide(DecisionSettings(**{**base.__dict__, "w_left": 0.0})).action
    c = session.decide(DecisionSettings(**{**base.__dict__, "left_kind": "ddpm", "right_kind": "flow"})).action
    assert not np.allclose(a, b) and not np.allclose(a, c)
    assert np.array_equal(a, session.decide(base).action)        # seeded: same settings, same action
    fig = session.landscape_figure()
    assert fig.axes
    with pytest.raises(ValueError, match="sampler"):
        DecisionSettings(sampler="rk4").validated()
    with pytest.raises(ValueError, match="^ee_weight"):
        DecisionSettings(ee_weight=-1.0).validated()
    with pytest.raises(ValueError, match="method"):
        session.decide(DecisionSettings(method="joint"))


def test_session_steps_with_intermediate_frames(session):
    session.reset(3)
    frames = []
    session.on_frame.append(frames.append)
    try:
        info = session.step(frame_every=8)
    finally:
        session.on_frame.clear()
    assert info["action"] is not None and len(frames) > 5
    assert len(session.executed) == 2 and session.t == 1


# ---------------------------------------------------------------------------- viewer server
def test_viewer_serves_on_loopback_and_resamples():
    from energyaction.viewer import Viewer
    with Viewer(TASK, models=None, port=0, landscape=True, speed=0.0) as v:
        assert v.host == "127.0.0.1" and v.url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(v.url, timeout=10) as r:
            page = r.read().decode("utf-8", "replace")
        assert "<html" in page.lower()
        # only viser's own client: a path outside it is not served from the file system
        for probe in ("../../../../etc/passwd", "..%2f..%2f..%2fetc%2fpasswd"):
            try:
                with urllib.request.urlopen(v.url + probe, timeout=10) as r:
                    assert b"root:" not in r.read()
            except urllib.error.HTTPError:
                pass
        a0 = v.view.action.copy()
        v._method.value = "independent"
        assert v.settings.method == "independent" and not np.allclose(v.view.action, a0)
        v.resample(gamma=0.2, method="full", sampler="midpoint", steps=4)
        assert v._sampler.value == "midpoint" and v.view.sampler == "midpoint"
        assert v._landscape.image.shape[2] == 3
        t0 = v.session.t
        v.step()
        assert v.session.t == t0 + 1
        v.reset(5)
        assert v.session.seed == 5 and v.session.t == 0


def test_viewer_warns_when_exposed():
    from energyaction.viewer.server import exposure_warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exposure_warning("127.0.0.1", 1)
    with pytest.warns(RuntimeWarning, match="authentication"):
        exposure_warning("0.0.0.0", 8080)


# ---------------------------------------------------------------------------- with a stage-2 folder
@pytest.fixture(scope="module")
def stage2(tmp_path_factory):
    """A real stage-2 folder (energyaction.train.transfer.run_stage2) with flow and DDPM arms, prior
    and joint policy, trained for a handful of steps: the layout `energyaction experiment` writes."""
    from energyaction import tasks as registry
    from energyaction.collect import collect
    from energyaction.policies.features import ObservationLayout
    from energyaction.train.data import load_samples
    from energyaction.train.stages import untrained_unimanual
    from energyaction.train.transfer import Stage2Config, run_stage2
    d = tmp_path_factory.mktemp("stage2")
    collect(TASK, 2, 0, str(d / "demos.h5"), progress=False)
    samples = load_samples([str(d / "demos.h5")])
    layout = ObservationLayout.from_observation(samples, num_tasks=len(registry.names()))
    small = {"network": {"hidden": 32, "depth": 1}}
    pre = {k: untrained_unimanual(layout, k, small) for k in ("flow", "ddpm")}
    cfg = Stage2Config(finetune_steps=5, prior_steps=5, joint_steps=5, batch_size=16, progress=False,
                       arm_kinds=("flow", "ddpm"), coordination=False, calibrate=False, policy_fields=small)
    run_stage2(pre, samples, layout, d / "models", cfg)
    return d / "models"


@pytest.mark.slow
def test_session_and_viewer_with_trained_models(stage2):
    from energyaction.viewer import DecisionSettings, EpisodeSession, Viewer
    s = EpisodeSession(TASK, models=stage2, seed=0)
    assert s.trained and s.source == "policy" and s.has_joint()
    assert s.available_kinds() == {"left": ["flow", "ddpm"], "right": ["flow", "ddpm"]}
    v_joint = s.decide(DecisionSettings(method="joint", candidates=2, resolution=5))
    v_mixed = s.decide(DecisionSettings(left_kind="ddpm", right_kind="flow", candidates=2, resolution=5))
    assert v_mixed.sampler == "ddpm" and not np.allclose(v_joint.action, v_mixed.action)
    with pytest.raises(ValueError, match="left_kind"):
        s.decide(DecisionSettings(left_kind="ddim"))
    s.step()                                              # executes the sampled action
    assert s.t == 1
    with Viewer(TASK, models=stage2, port=0, landscape=False, speed=0.0) as v:
        assert "joint" in v._method.options and v._left_kind.options == ("flow", "ddpm")
        v._method.value = "joint"
        assert v.view.settings.method == "joint"
        v._left_kind.value = "ddpm"
        assert v.view.settings.left_kind == "ddpm" and v.error is None
        v.play()
        deadline = time.monotonic() + 60
        while v.session.t == 0 and time.monotonic() < deadline:
            time.sleep(0.1)
        v.pause()
        assert v.session.t >= 1


@needs_egl
@pytest.mark.slow
def test_record_a_trained_method(stage2, tmp_path):
    from energyaction.viewer import record_episode
    res = record_episode(TASK, tmp_path / "full.mp4", method="full[ddpm+flow]", models=stage2, fps=10, width=96,
                         height=64, max_keyposes=2)
    assert res.keyposes >= 1 and res.num_frames > 2 and res.path.exists()


def test_view_command_serves_for_a_while_and_stops(capsys, tmp_path):
    assert cli.main(["view", "--task", TASK, "--port", "0", "--duration", "0.5", "--speed", "0"]) == 0
    assert "http://127.0.0.1:" in capsys.readouterr().out
    assert cli.main(["view", "--task", TASK, "--models", str(tmp_path / "missing"), "--port", "0",
                     "--duration", "0"]) == 1
    assert "models" in capsys.readouterr().err
    assert cli.main(["view", "--task", TASK, "--method", "nope", "--port", "0", "--duration", "0"]) == 2
