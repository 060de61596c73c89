"""Condition vectors for the policies, computed in NumPy from the shared observation contract.

Every policy network takes its condition as one flat float32 vector ``cond`` (the C++ fields feed
it to the MLP unchanged; a dropped condition is the zero vector). The vector for arm ``i`` is
expressed in that arm's base frame (bases face +x, so only the translation differs), which lets
one unimanual network serve either arm (docs/design.md §2, §3):

==========================  ======================================================================
block                       contents (per row)
==========================  ======================================================================
object slots    S×(F+1)     per slot: position − base (3), 6-D rotation (6), size (3), type one-hot
                            (F−12), each multiplied by the slot mask, then the mask itself (1)
proprio         10+(P−8)    own arm: TCP [position − base (3), 6-D rotation (6), gripper (1)],
                            then the rest of its proprio row (joint positions 7, opening 1)
other arm       10+1        the other arm's TCP [position − own base (3), 6-D rotation (6),
                            gripper (1)] and gripper opening (1): with the object slots this is the
                            shared observation o_t of the paper, in which both arms are visible
history         3×10        own arm's last 3 executed keyposes, oldest first, same 10-D form
task            T           one-hot of ``task_id`` over the registry (T = number of tasks)
arm             2           one-hot (left, right)
present         1           1 (so the dropped, all-zero condition is never a real condition)
==========================  ======================================================================

Object slots of rotationally symmetric objects carry a canonical rotation: a ball's rotation is
the identity, an axially symmetric object (cylinder: button, cup, bottle, plate) keeps only the
direction of its axis (the minimal rotation taking world z to it), so a spin about the symmetry
axis, which no camera could see, does not change the condition.

Continuous columns are standardised with statistics fitted on training data
(:meth:`ConditionEncoder.fit`); one-hots, masks and the ``present`` flag are left as they are.
Scales cannot collapse: each column's spread is floored at a physical scale
(:data:`SCALE_FLOORS`: 5 cm for positions, 0.25 for rotation entries, 2 cm for sizes, 0.2 rad for
joints, 1 cm for the gripper opening), because stage 2 meets states stage 1 never saw (the other
arm moving, a column that barely varied in pre-training); standardised values are then clipped
to ±:data:`CLIP` (5). On the demo's bimanual tasks, fine-tuned from stage-1 statistics, closed-loop
inputs stay within the floors' reach (test_policies_features.py checks the bound on rollouts).
The joint (no-composition) policy uses ``[c_L; c_R]``, the same layout as the composed field.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Mapping, Optional

import numpy as np

from .. import action as _action

ARMS = ("left", "right")
#: Arm base positions in the world frame (m); both bases have the world orientation.
ARM_BASES = _action.ARM_BASES
#: Keypose history length (executed keyposes per arm, oldest first).
HISTORY = 3
_SLOT_GEOMETRY = 12  # position 3 + rotation 6 + size 3
_KEYPOSE_FEATURES = 10
_OTHER_ARM_FEATURES = _KEYPOSE_FEATURES + 1  # other arm's TCP keypose + gripper opening
#: Standardised condition entries are clipped to [-CLIP, CLIP].
CLIP = 5.0
#: Smallest spread (physical units) a standardised column may get, per kind of column.
SCALE_FLOORS = {"position": 0.05, "rotation": 0.25, "size": 0.02, "joint": 0.2, "opening": 0.01}
#: Object types whose orientation carries no information (sphere) or only an axis (cylinders).
SPHERICAL_TYPES = ("ball",)
AXIAL_TYPES = ("button", "cup", "bottle", "plate")


def arm_index(arm) -> int:
    """``"left"``/``0`` → 0, ``"right"``/``1`` → 1; anything else raises ``ValueError``."""
    if isinstance(arm, str):
        if arm not in ARMS:
            raise ValueError(f"arm: expected 'left' or 'right', got {arm!r}")
        return ARMS.index(arm)
    if int(arm) not in (0, 1):
        raise ValueError(f"arm: expected 0 (left) or 1 (right), got {arm!r}")
    return int(arm)


def quat_to_r6(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) xyzw → (..., 6): first column then second column of R."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    q = q / np.where(n > 0, n, 1.0)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    c0 = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], axis=-1)
    c1 = np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], axis=-1)
    return np.concatenate([c0, c1], axis=-1)


def keypose_features(keypose: np.ndarray, base: np.ndarray) -> np.ndarray:
    """Keyposes (..., 8) ``[p, q_xyzw, g]`` world frame → (..., 10) ``[p − base, r6, g]``."""
    keypose = np.asarray(keypose, dtype=np.float64)
    if keypose.shape[-1] != 8:
        raise ValueError(f"keypose: expected last dimension 8, got shape {keypose.shape}")
    return np.concatenate([keypose[..., :3] - base, quat_to_r6(keypose[..., 3:7]), keypose[..., 7:8]], axis=-1)


class ObservationBatch(dict):
    """A checked, batched observation (:func:`observation_batch`'s result): passing it again
    returns it unchanged, so one policy decision converts its observation once."""


def observation_batch(obs: Mapping[str, np.ndarray]) -> ObservationBatch:
    """Accept one observation, a batch, or ``DemoReader.samples()`` (keys ``obs/<key>``); return
    a batched dict with keys ``object_slots`` (B,S,F), ``object_mask`` (B,S), ``proprio`` (B,2,P),
    ``task_id`` (B,). An :class:`ObservationBatch` is returned as it is."""
    if isinstance(obs, ObservationBatch):
        return obs
    out = {}
    for key in ("object_slots", "object_mask", "proprio", "task_id"):
        value = obs.get(key, obs.get("obs/" + key))
        if value is None:
            raise ValueError(f"obs: missing key {key!r} (have {sorted(obs)})")
        out[key] = np.asarray(value)
    if out["object_slots"].ndim == 2:
        out = {k: v[None] for k, v in out.items()}
    if out["object_slots"].ndim != 3:
        raise ValueError(f"obs['object_slots']: expected shape (S, F) or (B, S, F), got {out['object_slots'].shape}")
    b = out["object_slots"].shape[0]
    out["task_id"] = out["task_id"].reshape(b).astype(np.int64)
    if out["object_mask"].shape != out["object_slots"].shape[:2]:
        raise ValueError(f"obs['object_mask']: expected shape {out['object_slots'].shape[:2]}, got {out['object_mask'].shape}")
    if out["proprio"].ndim != 3 or out["proprio"].shape[:2] != (b, 2) or out["proprio"].shape[2] < 8:
        raise ValueError(f"obs['proprio']: expected shape (B, 2, P>=8) with B={b}, got {out['proprio'].shape}")
    return ObservationBatch(out)


@dataclass(frozen=True)
class ObservationLayout:
    """Sizes of the observation contract: slots S, slot features F, proprio width P, tasks T."""

    num_slots: int
    slot_features: int
    proprio_dim: int
    num_tasks: int

    def __post_init__(self):
        if self.num_slots < 1:
            raise ValueError(f"num_slots: expected >= 1, got {self.num_slots}")
        if self.slot_features < _SLOT_GEOMETRY:
            raise ValueError(f"slot_features: expected >= {_SLOT_GEOMETRY}, got {self.slot_features}")
        if self.proprio_dim < 8:
            raise ValueError(f"proprio_dim: expected >= 8, got {self.proprio_dim}")
        if self.num_tasks < 1:
            raise ValueError(f"num_tasks: expected >= 1, got {self.num_tasks}")

    @classmethod
    def from_observation(cls, obs: Mapping[str, np.ndarray], num_tasks: int) -> "ObservationLayout":
        o = observation_batch(obs)
        return cls(o["object_slots"].shape[1], o["object_slots"].shape[2], o["proprio"].shape[2], int(num_tasks))

    @property
    def arm_cond_dim(self) -> int:
        """Width C of one arm's condition vector."""
        return (self.num_slots * (self.slot_features + 1) + _KEYPOSE_FEATURES + (self.proprio_dim - 8)
                + _OTHER_ARM_FEATURES + HISTORY * _KEYPOSE_FEATURES + self.num_tasks + 2 + 1)

    def continuous_columns(self) -> np.ndarray:
        """Boolean (C,) mask of the columns that are standardised."""
        slot = np.zeros(self.slot_features + 1, dtype=bool)
        slot[:_SLOT_GEOMETRY] = True
        kp = np.ones(_KEYPOSE_FEATURES, dtype=bool)
        kp[-1] = False  # gripper state in {0, 1}
        return np.concatenate([
            np.tile(slot, self.num_slots), kp, np.ones(self.proprio_dim - 8, dtype=bool),
            kp, [True], np.tile(kp, HISTORY), np.zeros(self.num_tasks + 3, dtype=bool)])

    def scale_floors(self) -> np.ndarray:
        """(C,) smallest allowed spread per column (:data:`SCALE_FLOORS`; 1 for columns that are
        not standardised)."""
        f = SCALE_FLOORS
        slot = np.ones(self.slot_features + 1)
        slot[0:3], slot[3:9], slot[9:12] = f["position"], f["rotation"], f["size"]
        kp = np.ones(_KEYPOSE_FEATURES)
        kp[0:3], kp[3:9] = f["position"], f["rotation"]
        rest = np.full(self.proprio_dim - 8, f["joint"])
        if rest.size:
            rest[-1] = f["opening"]   # proprio tail: joints (7), then the gripper opening
        return np.concatenate([np.tile(slot, self.num_slots), kp, rest, kp, [f["opening"]],
                               np.tile(kp, HISTORY), np.ones(self.num_tasks + 3)])


def raw_arm_features(obs: Mapping[str, np.ndarray], history: np.ndarray, arm, layout: ObservationLayout) -> np.ndarray:
    """Unstandardised condition for ``arm``: (B, C) float64 (see the module table).

    history: (B, 3, 16) or (3, 16) bimanual keyposes ``[a_L; a_R]``, oldest first."""
    i = arm_index(arm)
    base = ARM_BASES[ARMS[i]]
    o = observation_batch(obs)
    b, s, f = o["object_slots"].shape
    if (s, f, o["proprio"].shape[2]) != (layout.num_slots, layout.slot_features, layout.proprio_dim):
        raise ValueError(f"obs: slots/proprio shapes {(s, f, o['proprio'].shape[2])} do not match the layout "
                         f"{(layout.num_slots, layout.slot_features, layout.proprio_dim)}")
    history = np.asarray(history, dtype=np.float64)
    if history.ndim == 2:
        history = history[None]
    if history.shape != (b, HISTORY, 16):
        raise ValueError(f"history: expected shape ({b}, {HISTORY}, 16), got {history.shape}")
    task = o["task_id"]
    if task.min() < 0 or task.max() >= layout.num_tasks:
        raise ValueError(f"obs['task_id']: expected values in [0, {layout.num_tasks}), got {task.min()}..{task.max()}")

    mask = o["object_mask"].astype(bool)
    slots = canonical_slot_rotations(o["object_slots"].astype(np.float64))
    slots[..., :3] -= base
    slots *= mask[..., None]
    slots = np.concatenate([slots, mask[..., None].astype(np.float64)], axis=-1).reshape(b, -1)

    prop = o["proprio"][:, i].astype(np.float64)
    prop = np.concatenate([keypose_features(prop[:, :8], base), prop[:, 8:]], axis=-1)
    other = o["proprio"][:, 1 - i].astype(np.float64)
    other = np.concatenate([keypose_features(other[:, :8], base), other[:, -1:]], axis=-1)
    hist = keypose_features(history[:, :, 8 * i:8 * i + 8], base).reshape(b, -1)
    task_onehot = np.eye(layout.num_tasks)[task]
    arm_onehot = np.zeros((b, 2))
    arm_onehot[:, i] = 1.0
    return np.concatenate([slots, prop, other, hist, task_onehot, arm_onehot, np.ones((b, 1))], axis=-1)


def canonical_slot_rotations(slots: np.ndarray) -> np.ndarray:
    """Copy of object slots (..., S, F) with canonical rotations for symmetric object types
    (:data:`SPHERICAL_TYPES`: identity; :data:`AXIAL_TYPES`: minimal rotation world z → axis)."""
    from ..tasks.base import OBJECT_TYPES
    slots = np.array(slots, dtype=np.float64)
    types = slots[..., _SLOT_GEOMETRY:]
    identity = np.array([1.0, 0, 0, 0, 1, 0])
    for name in SPHERICAL_TYPES:
        rows = types[..., OBJECT_TYPES.index(name)] > 0.5
        slots[rows, 3:9] = identity
    for name in AXIAL_TYPES:
        rows = types[..., OBJECT_TYPES.index(name)] > 0.5
        if rows.any():
            slots[rows, 3:9] = _axis_rotation_r6(slots[rows, 3:9])
    return slots


def _axis_rotation_r6(r6: np.ndarray) -> np.ndarray:
    """(N, 6) rotations → (N, 6) minimal rotations taking world z to each rotation's z axis."""
    c0, c1 = r6[:, :3], r6[:, 3:]
    z = np.cross(c0, c1)
    z /= np.maximum(np.linalg.norm(z, axis=-1, keepdims=True), 1e-12)
    # Rodrigues for e_z → z: R = I + [k]x + [k]x^2 / (1 + cos), k = e_z × z, cos = z_z.
    kx, ky, cos = -z[:, 1], z[:, 0], z[:, 2]
    inv = 1.0 / np.maximum(1.0 + cos, 1e-9)
    col0 = np.stack([1 - ky * ky * inv, kx * ky * inv, -ky], axis=-1)
    col1 = np.stack([kx * ky * inv, 1 - kx * kx * inv, kx], axis=-1)
    flipped = cos < -1 + 1e-9                  # axis pointing straight down: rotate pi about x
    col0[flipped], col1[flipped] = [1.0, 0, 0], [0, -1.0, 0]
    return np.concatenate([col0, col1], axis=-1)


class ConditionEncoder:
    """Builds standardised condition vectors: per-arm (C,) or joint ``[c_L; c_R]`` (2C,).

    ``mean``/``std`` are (C,) and only act on :meth:`ObservationLayout.continuous_columns`."""

    def __init__(self, layout: ObservationLayout, mean: Optional[np.ndarray] = None, std: Optional[np.ndarray] = None):
        self.layout = layout
        c = layout.arm_cond_dim
        self.mean = np.zeros(c) if mean is None else np.asarray(mean, dtype=np.float64).reshape(c)
        self.std = np.ones(c) if std is None else np.asarray(std, dtype=np.float64).reshape(c)
        if not (np.all(np.isfinite(self.mean)) and np.all(self.std > 0)):
            raise ValueError("std: expected positive finite normalisation statistics")

    @property
    def arm_dim(self) -> int:
        return self.layout.arm_cond_dim

    def fit(self, obs: Mapping[str, np.ndarray], history: np.ndarray, arms) -> "ConditionEncoder":
        """Fit the statistics on samples; ``arms``: (B,) arm index per row (0/1), or one arm."""
        o = observation_batch(obs)
        b = o["task_id"].shape[0]
        arms = np.broadcast_to(np.asarray([arm_index(a) for a in np.atleast_1d(arms)]), (b,))
        feats = np.empty((b, self.arm_dim))
        for i in (0, 1):
            rows = arms == i
            if rows.any():
                feats[rows] = raw_arm_features({k: v[rows] for k, v in o.items()}, np.asarray(history)[rows], i, self.layout)
        cont = self.layout.continuous_columns()
        mean, std = feats.mean(axis=0), feats.std(axis=0)
        self.mean = np.where(cont, mean, 0.0)
        self.std = np.where(cont, np.maximum(std, self.layout.scale_floors()), 1.0)
        return self

    def standardise(self, raw: np.ndarray, clip: bool = True) -> np.ndarray:
        """Raw features (B, C) → standardised (B, C) float64, clipped to ±CLIP unless ``clip=False``."""
        z = (np.asarray(raw, dtype=np.float64) - self.mean) / self.std
        return np.clip(z, -CLIP, CLIP) if clip else z

    def arm(self, obs: Mapping[str, np.ndarray], history: np.ndarray, arm) -> np.ndarray:
        """Standardised condition of ``arm``: (B, C) float32, entries within ±CLIP."""
        return self.standardise(raw_arm_features(obs, history, arm, self.layout)).astype(np.float32)

    def arms(self, obs: Mapping[str, np.ndarray], history: np.ndarray, arms: np.ndarray) -> np.ndarray:
        """Per-row arm choice (B,) → (B, C) float32."""
        o = observation_batch(obs)
        arms = np.asarray(arms).reshape(-1)
        out = np.empty((arms.shape[0], self.arm_dim), dtype=np.float32)
        for i in (0, 1):
            rows = arms == i
            if rows.any():
                out[rows] = self.arm({k: v[rows] for k, v in o.items()}, np.asarray(history)[rows], i)
        return out

    def joint(self, obs: Mapping[str, np.ndarray], history: np.ndarray) -> np.ndarray:
        """``[c_L; c_R]``: (B, 2C) float32, the condition of composed fields and joint policies."""
        return np.concatenate([self.arm(obs, history, 0), self.arm(obs, history, 1)], axis=-1)

    def state_dict(self) -> dict:
        return {"layout": asdict(self.layout), "mean": self.mean.tolist(), "std": self.std.tolist()}

    @classmethod
    def from_state_dict(cls, state: Mapping) -> "ConditionEncoder":
        try:
            return cls(ObservationLayout(**state["layout"]), np.asarray(state["mean"]), np.asarray(state["std"]))
        except (KeyError, TypeError) as e:
            raise ValueError(f"state: not a ConditionEncoder state ({e})") from None
