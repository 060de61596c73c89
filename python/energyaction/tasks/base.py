"""Task base class: seeded scene randomisation, scripted keypose expert, success, fixed-size state.

Every task, unimanual or bimanual, exposes the same observation (shapes fixed across tasks):

- ``object_slots`` (NUM_SLOTS, SLOT_FEATURES) float32: per slot position (3, m, world), 6-D rotation
  (6, first two columns of the rotation matrix), size (3, full extents, m), type one-hot
  (len(OBJECT_TYPES)). Slots are filled in task order: the object the instruction refers to first
  (the thing to grasp/push/press), then its goal (zone, container, handle), then the others
  (distractors last); unused slots are zero.
- ``object_mask`` (NUM_SLOTS,) bool: which slots hold an object.
- ``proprio`` (2, PROPRIO_DIM) float32: per arm, left first: TCP keypose [p(3), q(4) xyzw, g] (g = last
  commanded gripper state, 1 open), joint positions (7, rad), gripper opening (1, m between fingers).
- ``task_id`` () int64: index of the task in ``energyaction.tasks.names()``.

The instruction is the string :attr:`Task.instruction` (not part of the array dict).
Actions are 16-D keyposes ``[a_L; a_R]``, each ``[p(3), q(4) xyzw, g]`` of the TCP frame
``panda_grasptarget`` in the world frame (docs/design.md §2).
"""
from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import ClassVar, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from .geometry import canonical_quat, rotation_6d

__all__ = ["NUM_SLOTS", "OBJECT_TYPES", "SLOT_FEATURES", "PROPRIO_DIM", "PROPRIO_JOINTS", "ACTION_DIM", "HISTORY_LEN", "ARMS",
           "ObjectState", "ExpertStep", "Task", "slot_array", "validate_action"]

NUM_SLOTS = 10
#: Task-agnostic object vocabulary shared by every task (the type one-hot of a slot).
OBJECT_TYPES: Tuple[str, ...] = (
    "target_zone", "button", "block", "ball", "box", "cup", "bottle", "plate", "tray", "item", "dirt",
    "broom", "dustpan", "drawer", "drawer_handle", "fridge", "door_handle", "oven", "laptop", "laptop_lid",
    "rope_end", "rope_segment",
)
SLOT_FEATURES = 3 + 6 + 3 + len(OBJECT_TYPES)
PROPRIO_DIM = 8 + 7 + 1
#: Columns of one arm's proprio row holding its joint positions (7, rad).
PROPRIO_JOINTS = slice(8, 15)
ACTION_DIM = 16
HISTORY_LEN = 3
ARMS = ("left", "right")
#: Segment rule of :meth:`Task.segment_is_cartesian`: a keypose is reached on straight TCP lines
#: when every arm that moves travels at most this far (m) and turns at most this much (rad).
CARTESIAN_MAX_TRANSLATION = 0.30
CARTESIAN_MAX_ROTATION = float(np.deg2rad(10.0))


@dataclass
class ObjectState:
    """One object slot: type (from OBJECT_TYPES), world position (3, m), orientation (4, xyzw),
    size (3, full extents, m)."""

    type: str
    position: np.ndarray
    orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    size: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class ExpertStep:
    """One expert keypose: ``action`` (16,) [a_L; a_R]; ``cartesian``: move the TCPs on straight lines
    (the executor's Cartesian mode) instead of joint-space interpolation; ``label`` says what it does.

    :meth:`Task.expert` overwrites ``cartesian`` with :meth:`Task.segment_is_cartesian`, the rule
    that also executes a policy's keyposes, so demonstrations and evaluation share one executor."""

    action: np.ndarray
    cartesian: bool = False
    label: str = ""


def slot_array(objects: Sequence[ObjectState]) -> Tuple[np.ndarray, np.ndarray]:
    """Object states -> (object_slots (NUM_SLOTS, SLOT_FEATURES) float32, object_mask (NUM_SLOTS,) bool)."""
    if len(objects) > NUM_SLOTS:
        raise ValueError(f"objects: at most {NUM_SLOTS} object slots, got {len(objects)}")
    slots = np.zeros((NUM_SLOTS, SLOT_FEATURES), dtype=np.float32)
    mask = np.zeros(NUM_SLOTS, dtype=bool)
    for i, obj in enumerate(objects):
        if obj.type not in OBJECT_TYPES:
            raise ValueError(f"objects[{i}].type: unknown object type {obj.type!r}; valid: {OBJECT_TYPES}")
        slots[i, 0:3] = np.asarray(obj.position, dtype=np.float64)
        slots[i, 3:9] = rotation_6d(obj.orientation)
        slots[i, 9:12] = np.asarray(obj.size, dtype=np.float64)
        slots[i, 12 + OBJECT_TYPES.index(obj.type)] = 1.0
        mask[i] = True
    return slots, mask


def validate_action(action) -> np.ndarray:
    """Check and normalise a 16-D bimanual keypose: finite, quaternions made unit (w >= 0),
    gripper clipped to [0, 1]. Returns a float64 copy."""
    a = np.array(action, dtype=np.float64).reshape(-1) if np.ndim(action) else np.array([action], dtype=np.float64)
    if a.shape != (ACTION_DIM,):
        raise ValueError(f"action: expected shape ({ACTION_DIM},) = [a_L; a_R] keyposes, got {np.shape(action)}")
    if not np.all(np.isfinite(a)):
        raise ValueError("action: expected finite values (found NaN or Inf)")
    for k in range(2):
        q = a[8 * k + 3: 8 * k + 7]
        n = np.linalg.norm(q)
        if n < 1e-6:
            raise ValueError(f"action: quaternion of arm {ARMS[k]} has zero norm")
        a[8 * k + 3: 8 * k + 7] = canonical_quat(q / n)
        a[8 * k + 7] = min(max(a[8 * k + 7], 0.0), 1.0)
    return a


class Task(abc.ABC):
    """Base class of every task.

    Subclasses set the class attributes ``name``, ``kind`` ("unimanual" or "bimanual"),
    ``variations`` (one description per variation) and implement the world hooks
    (``_build``, ``_objects``, ``_proprio``, ``_execute``, ``_current_keypose``) and the task hooks
    (``_expert``, ``_success``, ``_instruction``).

    Args:
        seed: seed of the initial state (domain randomisation); the task is reset on construction.
        arm: unimanual tasks: "left", "right" or None (drawn from the seed); bimanual: None or "both".
        variation: variation index (None: drawn from the seed).
    """

    name: ClassVar[str] = ""
    kind: ClassVar[str] = "unimanual"
    variations: ClassVar[Tuple[str, ...]] = ("default",)
    #: Keypose budget of one episode (the Gymnasium env truncates after it).
    max_keyposes: ClassVar[int] = 12

    def __init__(self, seed: int = 0, *, arm: Optional[str] = None, variation: Optional[int] = None):
        if self.kind not in ("unimanual", "bimanual"):
            raise ValueError(f"kind: expected 'unimanual' or 'bimanual', got {self.kind!r}")
        if self.kind == "bimanual":
            if arm not in (None, "both"):
                raise ValueError(f"arm: bimanual task {self.name!r} uses both arms (arm=None or 'both'), got {arm!r}")
        elif arm not in (None, "left", "right"):
            raise ValueError(f"arm: expected 'left', 'right' or None (drawn from the seed), got {arm!r}")
        self._arm_request = arm
        self._variation_request = variation
        self.seed: int = 0
        self.variation: int = 0
        self.arm: str = "both"
        self._history = np.zeros((HISTORY_LEN, ACTION_DIM))
        self._num_steps = 0
        self.reset(seed)

    # ------------------------------------------------------------------ public API
    @property
    def task_id(self) -> int:
        from . import task_id
        return task_id(self.name)

    @property
    def instruction(self) -> str:
        """Language instruction of the current episode."""
        return self._instruction()

    @property
    def history(self) -> np.ndarray:
        """(3, 16) last three executed keyposes, oldest first (initial pose repeated at start)."""
        return self._history.copy()

    @property
    def num_steps(self) -> int:
        """Keyposes executed since the last reset."""
        return self._num_steps

    def reset(self, seed: Optional[int] = None, variation: Optional[int] = None) -> Dict[str, np.ndarray]:
        """Rebuild the initial state from ``seed`` (default: the current seed) and return the observation."""
        if seed is not None:
            if not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed: expected a non-negative int, got {seed!r}")
            self.seed = int(seed)
        rng = np.random.default_rng([self.seed, _name_key(self.name)])
        if self.kind == "bimanual":
            self.arm = "both"
        else:
            drawn = ARMS[int(rng.integers(2))]
            self.arm = self._arm_request or drawn
        v = variation if variation is not None else self._variation_request
        drawn_v = int(rng.integers(len(self.variations)))
        if v is None:
            v = drawn_v
        if not isinstance(v, (int, np.integer)) or not 0 <= v < len(self.variations):
            raise ValueError(f"variation: expected 0 <= variation < {len(self.variations)} for task "
                             f"{self.name!r}, got {v!r}")
        self.variation = int(v)
        self._build(rng)
        self._history = np.repeat(self.current_keypose()[None], HISTORY_LEN, axis=0)
        self._num_steps = 0
        return self.observation()

    def observation(self) -> Dict[str, np.ndarray]:
        """State observation with fixed shapes (see module docstring)."""
        slots, mask = slot_array(self._objects())
        proprio = np.asarray(self._proprio(), dtype=np.float32)
        if proprio.shape != (2, PROPRIO_DIM):
            raise RuntimeError(f"{type(self).__name__}._proprio: expected shape (2, {PROPRIO_DIM}), got {proprio.shape}")
        return {"object_slots": slots, "object_mask": mask, "proprio": proprio,
                "task_id": np.array(self.task_id, dtype=np.int64)}

    def current_keypose(self) -> np.ndarray:
        """(16,) current TCP keyposes [a_L; a_R] (g = last commanded gripper state)."""
        return validate_action(self._current_keypose())

    def segment_is_cartesian(self, action) -> bool:
        """Whether the segment from the current keypose to ``action`` (16,) runs on straight TCP
        lines: every arm that moves (more than 2 mm or 1 degree) travels at most
        :data:`CARTESIAN_MAX_TRANSLATION` and turns at most :data:`CARTESIAN_MAX_ROTATION`
        (approach, press, lift, push, pull); longer or turning moves use joint-space interpolation.
        Measured on the experts (27 tasks x 6 seeds): 161 of 162 episodes succeed under this rule."""
        a = validate_action(action)
        cur = self.current_keypose()
        for i in range(2):
            x, c = a[8 * i:8 * i + 8], cur[8 * i:8 * i + 8]
            dist = float(np.linalg.norm(x[:3] - c[:3]))
            qa, qc = x[3:7] / np.linalg.norm(x[3:7]), c[3:7] / np.linalg.norm(c[3:7])
            turn = 2.0 * float(np.arccos(min(1.0, abs(float(qa @ qc)))))
            moves = dist > 0.002 or turn > np.deg2rad(1.0)
            if moves and (dist > CARTESIAN_MAX_TRANSLATION or turn > CARTESIAN_MAX_ROTATION):
                return False
        return True

    def step(self, action, cartesian: Optional[bool] = None) -> Dict[str, object]:
        """Execute one bimanual keypose (both arms move together). ``cartesian``: straight-line TCP
        motion; None (default) applies :meth:`segment_is_cartesian`, the executor that the experts'
        demonstrations were recorded with. Returns the executor report (at least ``reached`` bool,
        ``why`` str, ``duration`` s, ``arm_contacts`` int, ``peak_force`` N)."""
        a = validate_action(action)
        if cartesian is None:
            cartesian = self.segment_is_cartesian(a)
        report = dict(self._execute(a, bool(cartesian)))
        self._history = np.concatenate([self._history[1:], a[None]], axis=0)
        self._num_steps += 1
        return report

    def expert(self) -> Iterator[ExpertStep]:
        """Scripted expert from the current state: yields one ExpertStep per keypose. It is a
        generator: each keypose is computed after the previous one has been executed with
        :meth:`step`, so it may react to the state."""
        for step in self._expert():
            step.action = validate_action(step.action)
            step.cartesian = self.segment_is_cartesian(step.action)
            yield step

    def success(self) -> bool:
        """Whether the task is solved in the current state."""
        return bool(self._success())

    def render(self, cameras: Sequence[str], size: int = 128) -> Dict[str, np.ndarray]:
        """Camera images ``{"<camera>_rgb": (H,W,3) uint8, "<camera>_depth": (H,W) float32 m}``
        (tasks without cameras raise ValueError)."""
        raise ValueError(f"cameras: task {self.name!r} has no cameras")

    def point_cloud(self, cameras: Sequence[str], size: int = 128, *, crop_min=None, crop_max=None,
                    voxel_size: float = 0.0, num_points: int = 0, seed: int = 0):
        """Fused world-frame point cloud of ``cameras``: (points (N, 3), colors (N, 3) uint8)."""
        raise ValueError(f"cameras: task {self.name!r} has no cameras")

    # ------------------------------------------------------------------ helpers for subclasses
    def compose(self, poses: Dict[str, np.ndarray]) -> np.ndarray:
        """16-D action from per-arm 8-D keyposes; an arm missing from ``poses`` holds its current keypose."""
        current = self.current_keypose()
        out = current.copy()
        for k, arm in enumerate(ARMS):
            if arm in poses:
                p = np.asarray(poses[arm], dtype=np.float64)
                if p.shape != (8,):
                    raise ValueError(f"poses[{arm!r}]: expected shape (8,), got {p.shape}")
                out[8 * k: 8 * k + 8] = p
        return out

    # ------------------------------------------------------------------ hooks
    @abc.abstractmethod
    def _build(self, rng: np.random.Generator) -> None:
        """Build/randomise the initial state (self.arm and self.variation are set)."""

    @abc.abstractmethod
    def _objects(self) -> List[ObjectState]:
        """Current object slots, in task order (at most NUM_SLOTS)."""

    @abc.abstractmethod
    def _proprio(self) -> np.ndarray:
        """(2, PROPRIO_DIM) proprioception, left arm first."""

    @abc.abstractmethod
    def _current_keypose(self) -> np.ndarray:
        """(16,) current TCP keyposes."""

    @abc.abstractmethod
    def _execute(self, action: np.ndarray, cartesian: bool) -> Dict[str, object]:
        """Execute a validated 16-D keypose, return the executor report."""

    @abc.abstractmethod
    def _expert(self) -> Iterator[ExpertStep]:
        """Scripted expert keyposes."""

    @abc.abstractmethod
    def _success(self) -> bool:
        """Success predicate."""

    @abc.abstractmethod
    def _instruction(self) -> str:
        """Instruction of the current variation."""


def _name_key(name: str) -> int:
    """Stable 32-bit key of a task name (mixes the task into the seed; Python's hash() is salted)."""
    h = 2166136261
    for ch in name.encode():
        h = ((h ^ ch) * 16777619) & 0xFFFFFFFF
    return h
