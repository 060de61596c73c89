"""Closed-loop rollouts: policy → next bimanual keypose → ``env.step`` until success or horizon."""
from __future__ import annotations

import time
import zlib
from dataclasses import asdict, dataclass, field
from typing import Callable, Dict, List, Mapping, Optional, Protocol, Sequence

import numpy as np

from ..collect import episode_seed


class Actor(Protocol):
    """Anything that maps an observation (env dict incl. ``history``) to a 16-D keypose. An
    optional ``reset(info)`` is called with the env's reset info at the start of each episode."""

    def act(self, obs: Mapping[str, np.ndarray], seed: int) -> "Decision": ...


@dataclass
class Decision:
    """One action: ``action`` (16,) keyposes; denoising ``steps``; ``field_evaluations``;
    ``ms``: wall time of the whole decision (conditioning + sampling + decoding)."""

    action: np.ndarray
    steps: int
    field_evaluations: int
    ms: float
    x: Optional[np.ndarray] = None  # internal 20-D sample


@dataclass
class EpisodeResult:
    seed: int
    success: bool
    keyposes: int
    arm_contacts: int
    collided: bool
    steps: List[int] = field(default_factory=list)
    field_evaluations: List[int] = field(default_factory=list)
    ms: List[float] = field(default_factory=list)
    unreached: int = 0
    error: str = ""

    def to_dict(self) -> Dict:
        return asdict(self)


def decision_seed(episode_seed: int, t: int) -> int:
    """Noise seed of decision ``t`` of an episode (deterministic, independent streams)."""
    return int(np.random.SeedSequence([int(episode_seed), int(t), 0x5EED]).generate_state(1, np.uint32)[0])


def rollout(env, actor: Actor, seed: int, max_keyposes: Optional[int] = None) -> EpisodeResult:
    """Run one episode of ``env`` (a :class:`energyaction.envs.TaskEnv`) from task seed ``seed``."""
    obs, info = env.reset(seed=int(seed))
    if hasattr(actor, "reset"):
        actor.reset(info)
    horizon = int(max_keyposes or env.max_keyposes)
    res = EpisodeResult(seed=int(seed), success=False, keyposes=0, arm_contacts=0, collided=False)
    for t in range(horizon):
        d = actor.act(obs, decision_seed(seed, t))
        res.steps.append(int(d.steps))
        res.field_evaluations.append(int(d.field_evaluations))
        res.ms.append(float(d.ms))
        obs, reward, terminated, truncated, info = env.step(d.action)
        res.keyposes += 1
        contacts = int(info.get("arm_contacts", 0))
        res.arm_contacts += contacts
        res.collided |= contacts > 0
        report = info.get("report") or {}
        if not report.get("reached", True):
            res.unreached += 1
        if info.get("success", False):
            res.success = True
        if terminated or truncated:
            break
    return res


def evaluate_actor(make_env: Callable[[], object], actor: Actor, seeds: Sequence[int],
                   progress: bool = False, desc: str = "eval") -> List[EpisodeResult]:
    """Roll ``actor`` out on every task seed in ``seeds`` (one env, reset per episode)."""
    from tqdm.auto import tqdm

    env = make_env()
    try:
        out = []
        for s in tqdm(list(seeds), desc=desc, disable=not progress, leave=False):
            out.append(rollout(env, actor, int(s)))
        return out
    finally:
        close = getattr(env, "close", None)
        if close:
            close()


def record_from_episodes(method: str, task: str, demos: int, seed: int, episodes: Sequence[EpisodeResult]) -> Dict:
    """The report record (see :mod:`energyaction.eval.report`) of one evaluated cell."""
    return {"method": method, "task": task, "demos": int(demos), "seed": int(seed), "episodes": len(episodes),
            "successes": int(sum(e.success for e in episodes)), "collisions": int(sum(e.collided for e in episodes)),
            "steps": [s for e in episodes for s in e.steps], "ms_per_action": [m for e in episodes for m in e.ms],
            "keyposes": [e.keyposes for e in episodes], "unreached": int(sum(e.unreached for e in episodes)),
            "episode_seeds": [e.seed for e in episodes], "episode_success": [bool(e.success) for e in episodes]}


def timed(fn: Callable, *args, **kwargs):
    """(result, milliseconds)."""
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, 1e3 * (time.perf_counter() - t0)


def evaluation_seeds(eval_seed: int, task: str, episodes: int) -> List[int]:
    """Task seeds of ``episodes`` evaluation episodes of ``task``:
    ``episode_seed(eval_seed + crc32(task) % 1000, k)``, a stream disjoint from the
    demonstrations' ``episode_seed(collect_seed, k)``."""
    return [episode_seed(int(eval_seed) + zlib.crc32(task.encode()) % 1000, k) for k in range(int(episodes))]
