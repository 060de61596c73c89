"""Kinematic stand-in tasks that follow the task/data contract exactly (tests, quick studies).

No physics: executing a keypose moves the TCP there at once; a gripper that closes within
``GRASP_RADIUS`` of a free object holds it, and a held object follows the TCP until the gripper
opens. Arm-arm contact is reported when the two TCPs come closer than ``CONTACT_DISTANCE``.

* ``synthetic_pick`` (unimanual, either arm): go above the block, down to it (close), lift it.
  Success: the block is held and at least 0.12 m above the table.
* ``synthetic_bimanual_pick`` (bimanual): the left arm picks block 0 and the right arm block 1,
  moving together. Success: both blocks held and lifted.

Call :func:`register_synthetic_tasks` to add them to ``energyaction.tasks`` (then ``collect``,
``make_env`` and the whole training/evaluation pipeline work on them).
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, Iterator, List, Optional

import numpy as np

from ..tasks.base import ExpertStep, ObjectState, Task

GRASP_RADIUS = 0.05
CONTACT_DISTANCE = 0.08
LIFT_HEIGHT = 0.12
_DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # xyzw: TCP z-axis pointing down
_HOME = (np.array([0.35, 0.30, 0.40]), np.array([0.35, -0.30, 0.40]))
_HOME_Q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


class _KinematicPick(Task):
    variations = ("default",)
    max_keyposes = 6
    n_blocks = 3
    #: task_id reported while the class is not registered (write_synthetic_demos without registry)
    unregistered_task_id = 0

    @property
    def task_id(self) -> int:
        from .. import tasks
        return tasks.task_id(self.name) if self.name in tasks.names() else int(self.unregistered_task_id)

    def _build(self, rng: np.random.Generator) -> None:
        self._tcp = [np.concatenate([_HOME[i] + rng.normal(0, 0.01, 3), _DOWN, [1.0]]) for i in (0, 1)]
        self._blocks = []
        for k in range(self.n_blocks):
            side = 1.0 if k % 2 == 0 else -1.0
            if self.kind == "unimanual" and k == 0:
                side = 1.0 if self.arm == "left" else -1.0
            self._blocks.append(np.array([rng.uniform(0.35, 0.65), side * rng.uniform(0.05, 0.35),
                                          rng.uniform(0.02, 0.05)]))
        self._held: List[Optional[int]] = [None, None]

    def _targets(self) -> Dict[int, int]:
        """arm index → block index it must pick."""
        if self.kind == "bimanual":
            return {0: 0, 1: 1}
        return {("left", "right").index(self.arm): 0}

    def _objects(self) -> List[ObjectState]:
        return [ObjectState("block", b.copy(), size=np.full(3, 0.04)) for b in self._blocks]

    def _proprio(self) -> np.ndarray:
        p = np.zeros((2, 16))
        for i in (0, 1):
            p[i, :8] = self._tcp[i]
            p[i, 8:15] = _HOME_Q
            p[i, 15] = 0.08 * self._tcp[i][7]
        return p

    def _current_keypose(self) -> np.ndarray:
        return np.concatenate(self._tcp)

    def _execute(self, action: np.ndarray, cartesian: bool) -> Dict[str, object]:
        for i in (0, 1):
            new = action[8 * i:8 * i + 8].copy()
            closing = new[7] < 0.5 <= self._tcp[i][7]
            opening = new[7] >= 0.5
            self._tcp[i] = new
            if opening:
                self._held[i] = None
            elif closing and self._held[i] is None:
                d = [np.linalg.norm(b - new[:3]) for b in self._blocks]
                k = int(np.argmin(d))
                if d[k] <= GRASP_RADIUS and k not in self._held:
                    self._held[i] = k
            if self._held[i] is not None:
                self._blocks[self._held[i]] = new[:3].copy()
        contact = int(np.linalg.norm(self._tcp[0][:3] - self._tcp[1][:3]) < CONTACT_DISTANCE)
        return {"reached": True, "why": "", "duration": 1.0, "arm_contacts": contact, "peak_force": 0.0}

    def _expert(self) -> Iterator[ExpertStep]:
        targets = self._targets()
        for dz, g in ((0.10, 1.0), (0.0, 0.0), (0.20, 0.0)):
            poses = {("left", "right")[i]: np.concatenate([self._blocks[k] + [0, 0, dz], _DOWN, [g]])
                     for i, k in targets.items()}
            yield ExpertStep(self.compose(poses), label=f"dz={dz}, g={g}")

    def _success(self) -> bool:
        return all(self._held[i] == k and self._blocks[k][2] >= LIFT_HEIGHT for i, k in self._targets().items())

    def _instruction(self) -> str:
        return "pick up the blocks" if self.kind == "bimanual" else "pick up the block"


class SyntheticPick(_KinematicPick):
    name = "synthetic_pick"
    kind = "unimanual"


class SyntheticBimanualPick(_KinematicPick):
    name = "synthetic_bimanual_pick"
    kind = "bimanual"


SYNTHETIC_TASKS = (SyntheticPick, SyntheticBimanualPick)


def register_synthetic_tasks() -> List[str]:
    """Register the stand-in tasks (idempotent); returns their names."""
    from .. import tasks
    for cls in SYNTHETIC_TASKS:
        if cls.name not in tasks.names():
            tasks.register(cls)
    return [cls.name for cls in SYNTHETIC_TASKS]


def unregister_synthetic_tasks() -> None:
    from .. import tasks
    for cls in SYNTHETIC_TASKS:
        if cls.name in tasks.names():
            tasks.unregister(cls.name)


def write_synthetic_demos(path, task: str, task_id: Optional[int] = None, episodes: int = 10,
                          kind: Optional[str] = None, seed: int = 0, arm: Optional[str] = None) -> Path:
    """Write ``episodes`` expert demos of a synthetic task with the DemoWriter (``task_id`` and
    ``kind`` are implied by the registry and the task; unimanual arms alternate unless ``arm``).

    Works without registering: the task_id recorded is the one given (default 0)."""
    from ..collect import record_episode
    from ..data import DemoWriter
    cls = {c.name: c for c in SYNTHETIC_TASKS}.get(task)
    if cls is None:
        cls = SyntheticBimanualPick if (kind == "bimanual" or "bimanual" in task) else SyntheticPick
    with DemoWriter(str(path), overwrite=True) as w:
        for k in range(episodes):
            a = None if cls.kind == "bimanual" else (arm or ("left", "right")[k % 2])
            t = cls(seed=seed * 100000 + k, arm=a)
            if task_id is not None:
                t.unregistered_task_id = int(task_id)
            ep = record_episode(t, seed * 100000 + k)
            if task_id is not None:
                ep.obs["task_id"] = np.full(len(ep), task_id, np.int64)
            w.add(ep)
    return Path(path)
