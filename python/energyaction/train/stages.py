"""The two training stages of EnergyAction (paper §4, docs/design.md §3–4).

Stage 1: pre-train ONE unimanual conditional policy on unimanual-task demonstrations from either
arm (inputs in the acting arm's base frame). Stage 2, per bimanual training set (N demos per
task): copy it into a left and a right policy and fine-tune each on its arm's half of the
bimanual demos; train the unconditional bimanual prior on the same demos; train the joint
bimanual policy from scratch (the no-composition baseline); train the coordination-weight network
contrastively and calibrate the energy thresholds (:mod:`energyaction.train.coordination`).
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Dict, Mapping, Optional

import numpy as np

from .. import policies as P
from ..policies.features import ConditionEncoder, ObservationLayout
from ..checkpoint import load_checkpoint, save_checkpoint
from ..policies.trained import POLICY_KIND, TrainedPolicy
from .data import joint_arrays, prior_arrays, unimanual_arrays
from .loop import TrainConfig, train_model

def _policy_loss(model, batch, gen):
    return model.loss(batch["x1"], batch.get("cond"), gen)


def _normalization(encoder: Optional[ConditionEncoder]) -> Dict[str, Any]:
    return {"condition": encoder.state_dict() if encoder is not None else None}


def fit_policy(policy: P.DenoisingPolicy, arrays: Mapping[str, np.ndarray], encoder: Optional[ConditionEncoder],
               role: str, train: TrainConfig, checkpoint: Optional[Path] = None, resume: bool = True,
               extra: Optional[Mapping] = None) -> TrainedPolicy:
    """Train ``policy`` on ``{"x1", ["cond"]}`` rows with :func:`train_model`; checkpoint holds
    the policy config, the role and the encoder statistics."""
    result = train_model(policy, arrays, _policy_loss, train, kind=POLICY_KIND,
                         model_config={"policy": policy.config.to_dict(), "role": role},
                         checkpoint=checkpoint, resume=resume, normalization=_normalization(encoder), extra=extra)
    return TrainedPolicy(policy, encoder, role, result, Path(checkpoint) if checkpoint else None)


def checkpoint_done(path: Optional[Path], steps: int) -> bool:
    """True when ``path`` is a policy checkpoint that already reached ``steps`` (or is the
    deliberately untrained stage 1 of :func:`untrained_unimanual`)."""
    if path is None or not Path(path).exists():
        return False
    ck = load_checkpoint(path, kind=POLICY_KIND)
    return int(ck["step"]) >= steps or ck["config"].get("role") == "untrained"


def bimanual_encoder(samples: Mapping[str, np.ndarray], layout: ObservationLayout) -> ConditionEncoder:
    """Condition statistics fitted on bimanual rows seen from both arms (each row twice)."""
    n = len(samples["target"])
    both = {k: np.concatenate([np.asarray(v), np.asarray(v)]) for k, v in samples.items()}
    return ConditionEncoder(layout).fit(both, both["history"], np.repeat([0, 1], n))


def _num_tasks() -> int:
    from .. import tasks
    return len(tasks.names())


def pretrain_unimanual(samples: Mapping[str, np.ndarray], layout: ObservationLayout, kind: str = "flow",
                       policy_fields: Optional[Mapping] = None, train: Optional[TrainConfig] = None,
                       checkpoint: Optional[Path] = None, resume: bool = True,
                       extra: Optional[Mapping] = None) -> TrainedPolicy:
    """Stage 1 on unimanual demos (``arm`` column 0/1 per row); ``extra`` is stored in the
    checkpoint beside the row count."""
    train = train or TrainConfig(desc=f"pretrain {kind}")
    arms = np.asarray(samples["arm"]).reshape(-1)
    encoder = ConditionEncoder(layout).fit(samples, samples["history"], arms)
    arrays = unimanual_arrays(samples, encoder)
    policy = P.unimanual_policy(kind, cond_dim=encoder.arm_dim, **dict(policy_fields or {}))
    return fit_policy(policy, arrays, encoder, "unimanual", train, checkpoint, resume,
                      extra={**dict(extra or {}), "rows": int(len(arms))})


def untrained_unimanual(layout: ObservationLayout, kind: str = "flow", policy_fields: Optional[Mapping] = None,
                        checkpoint: Optional[Path] = None) -> TrainedPolicy:
    """The "no pre-training" stage 1 (paper Fig. 4 at 0 tasks): a freshly initialised unimanual
    policy without condition statistics, saved at step 0 (role ``"untrained"``). Stage 2 then
    fits the statistics on its bimanual rows and trains the arms from this initialisation."""
    policy = P.unimanual_policy(kind, cond_dim=layout.arm_cond_dim, **dict(policy_fields or {}))
    if checkpoint is not None:
        save_checkpoint(checkpoint, kind=POLICY_KIND, step=0, config={"policy": policy.config.to_dict(),
                        "role": "untrained"}, model=policy.state_dict(), normalization={"condition": None})
    return TrainedPolicy(policy, None, "untrained", None, Path(checkpoint) if checkpoint else None)


def finetune_arm(pretrained: TrainedPolicy, samples: Mapping[str, np.ndarray], arm: int,
                 train: Optional[TrainConfig] = None, checkpoint: Optional[Path] = None,
                 resume: bool = True) -> TrainedPolicy:
    """Stage 2: a copy of the pre-trained policy fine-tuned on ``arm``'s half of bimanual demos.

    Keeps the stage-1 condition statistics (the network was trained with them); an untrained
    stage 1 (:func:`untrained_unimanual`) gets statistics fitted on the bimanual rows (both arms'
    views, as the joint policy's)."""
    name = P.ARMS[arm]
    train = train or TrainConfig(desc=f"finetune {name}")
    policy = P.policy_from_config(pretrained.policy.config)
    policy.load_state_dict(copy.deepcopy(pretrained.policy.state_dict()))
    if pretrained.encoder is None:
        layout = ObservationLayout.from_observation(samples, num_tasks=_num_tasks())
        if layout.arm_cond_dim != int(pretrained.policy.config.cond_dim):
            raise ValueError(f"pretrained: untrained policy takes cond_dim {pretrained.policy.config.cond_dim}, "
                             f"the bimanual samples give {layout.arm_cond_dim}")
        encoder = bimanual_encoder(samples, layout)
    else:
        encoder = ConditionEncoder.from_state_dict(pretrained.encoder.state_dict())
    arrays = unimanual_arrays(samples, encoder, arm=arm)
    return fit_policy(policy, arrays, encoder, name, train, checkpoint, resume,
                      extra={"rows": int(len(arrays["x1"]))})


def train_prior(samples: Mapping[str, np.ndarray], kind: str = "flow", policy_fields: Optional[Mapping] = None,
                train: Optional[TrainConfig] = None, checkpoint: Optional[Path] = None,
                resume: bool = True) -> TrainedPolicy:
    """Stage 2: the unconditional 20-D bimanual prior on the bimanual demos."""
    train = train or TrainConfig(desc="prior")
    policy = P.bimanual_prior(kind, **dict(policy_fields or {}))
    return fit_policy(policy, prior_arrays(samples), None, "prior", train, checkpoint, resume)


def train_joint(samples: Mapping[str, np.ndarray], layout: ObservationLayout, kind: str = "flow",
                policy_fields: Optional[Mapping] = None, train: Optional[TrainConfig] = None,
                checkpoint: Optional[Path] = None, resume: bool = True) -> TrainedPolicy:
    """The joint bimanual conditional policy from scratch on the bimanual demos (baseline).

    Its encoder is fitted on the bimanual rows (both arms' views)."""
    train = train or TrainConfig(desc="joint")
    encoder = bimanual_encoder(samples, layout)
    policy = P.joint_policy(kind, cond_dim=2 * encoder.arm_dim, **dict(policy_fields or {}))
    return fit_policy(policy, joint_arrays(samples, encoder), encoder, "joint", train, checkpoint, resume)
