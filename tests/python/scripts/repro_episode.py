"""One closed-loop episode of a guided composed policy (random-init networks) on a real bimanual
task; prints a hash of every action, the per-episode outcome and the final observation.

argv[1]: bytes to malloc before anything is built (moves the C heap, hence buffer alignment).
Run by tests/python/test_reproducibility.py in fresh interpreters."""
import ctypes
import hashlib
import sys

import numpy as np

_heap = [ctypes.CDLL(None).malloc(int(sys.argv[1]))] if len(sys.argv) > 1 and int(sys.argv[1]) > 0 else []

from energyaction import compose, denoise, energy, envs, nn, tasks  # noqa: E402
from energyaction.eval.methods import FieldActor  # noqa: E402
from energyaction.modelset import ModelSet  # noqa: E402
from energyaction.eval.rollout import rollout  # noqa: E402
from energyaction.policies.features import ConditionEncoder, ObservationLayout  # noqa: E402

env = envs.make_env("coordinated_lift_ball", max_keyposes=3)
obs, _ = env.reset(seed=5)
enc = ConditionEncoder(ObservationLayout.from_observation(obs, num_tasks=len(tasks.names())))
spec = nn.make_denoiser_spec(10, cond_dim=enc.arm_dim, hidden=96, depth=3)
arm = lambda s: denoise.FlowPolicy(nn.Network(spec, nn.init_weights(spec, seed=s)))
pspec = nn.make_denoiser_spec(20, cond_dim=0, hidden=96, depth=3)
prior = denoise.FlowPolicy(nn.Network(pspec, nn.init_weights(pspec, seed=3)))
composed = compose.ComposedField(arm(1), arm(2), prior)
guided = energy.GuidedField(composed, energy.CoordinationEnergy(energy.CoordinationParams()))


def cond_fn(o, h):
    return np.concatenate([enc.joint(o, h), ModelSet.context(h, o["proprio"])], axis=-1).astype(np.float64)


class Recorder:
    def __init__(self, actor):
        self.actor, self.actions = actor, []

    def act(self, o, seed):
        d = self.actor.act(o, seed)
        self.actions.append(np.asarray(d.x, np.float64).tobytes())
        return d


actor = Recorder(FieldActor(guided, cond_fn, "flow", 5))
res = rollout(env, actor, seed=5)
final = env.task.observation()
h = hashlib.sha256(b"".join(actor.actions))
h.update(np.asarray(final["proprio"]).tobytes())
h.update(np.asarray(final["object_slots"]).tobytes())
print(h.hexdigest()[:16], int(res.success), res.arm_contacts, res.keyposes)
