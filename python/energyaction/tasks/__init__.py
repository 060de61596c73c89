"""Task suite: registry, Task base class and the built-in unimanual and bimanual tasks.

>>> import energyaction.tasks as T
>>> T.names("bimanual")[:2]
>>> task = T.make("push_button", seed=3, arm="right")
>>> for step in task.expert():
...     report = task.step(step.action, cartesian=step.cartesian)
>>> task.success()

``task_id`` of a task is its index in ``names()`` (unimanual tasks first, then bimanual, in
registration order).

Built-in tasks (heights relative to the table top at z = 0; RLBench2 heights are theirs minus
their table height 0.752 m). Unimanual, either arm (``arm=``), objects in front of that arm:

==============================  ===============================================================
reach_target                    TCP within 3 cm of a floating target
push_button                     button cap pressed down > 7 mm (3 colours)
pick_and_lift_block             block held and > 0.15 m up (3 colours)
open_drawer / close_drawer      drawer (bottom/middle/top) > 70 % open / < 3 cm open
push_box                        box centre inside a 12 cm target zone
pick_up_cup                     the named cup (of two) held and lifted 10 cm
lift_ball                       small ball held and > 0.15 m up
slide_block_to_target           block slid sideways onto a 10 cm target
stack_blocks                    red block resting on the green block, released
place_item_on_plate             item resting on the plate, released
take_item_out_of_tray           item on the table outside the tray, released
put_item_in_drawer              item inside the pre-opened drawer, released
sweep_to_dustpan                all 5 dirt pieces inside the dustpan (broom held)
==============================  ===============================================================

Bimanual (RLBench2 analogues):

==================================  ===========================================================
dual_push_buttons                   the two named buttons (of 3) pressed, one per arm
coordinated_lift_ball               ball (r 9 cm) squeezed and lifted, centre >= 0.2 m
coordinated_push_box                long box pushed into the target area by both grippers
handover_item_easy / handover_item  target bar (of 1 / 5 colours) held by the right gripper only,
                                    >= 0.05 m above the table
coordinated_lift_tray               tray and item >= 0.45 m, tray level (< 10 deg), both holding
bimanual_pick_plate                 plate lifted from its stand, >= 0.25 m
bimanual_pick_laptop                closed laptop lifted from its stand, lid >= 0.25 m
coordinated_put_item_in_drawer      left opens the named drawer, right puts the item in; released
coordinated_put_bottle_in_fridge    left swings the door open, right puts the bottle inside; both
                                    grippers empty
bimanual_straighten_rope            rope head and tail each inside its 10 cm zone
bimanual_sweep_to_dustpan           left holds the dustpan, right sweeps all 5 dirt pieces in
coordinated_take_tray_out_of_oven   tray pulled out of the (open) oven, both grippers empty
==================================  ===========================================================

Experts are scripted keypose sequences computed from the state; grasps are physical (friction),
none uses the scene's grasp assist.
"""
from __future__ import annotations

from typing import Dict, List, Optional, Type

from .base import (ACTION_DIM, ARMS, HISTORY_LEN, NUM_SLOTS, OBJECT_TYPES, PROPRIO_DIM, SLOT_FEATURES,
                   ExpertStep, ObjectState, Task, slot_array, validate_action)

__all__ = ["Task", "ExpertStep", "ObjectState", "make", "names", "register", "unregister", "task_class",
           "task_id", "NUM_SLOTS", "OBJECT_TYPES", "SLOT_FEATURES", "PROPRIO_DIM", "ACTION_DIM", "HISTORY_LEN",
           "ARMS", "slot_array", "validate_action"]

KINDS = ("unimanual", "bimanual")
_REGISTRY: Dict[str, Type[Task]] = {}


def register(cls: Type[Task]) -> Type[Task]:
    """Class decorator: add a Task subclass to the registry under ``cls.name``."""
    if not (isinstance(cls, type) and issubclass(cls, Task)):
        raise ValueError(f"cls: expected a Task subclass, got {cls!r}")
    if not cls.name or not cls.name.isidentifier():
        raise ValueError(f"cls.name: expected an identifier-like task name, got {cls.name!r}")
    if cls.kind not in KINDS:
        raise ValueError(f"cls.kind: expected one of {KINDS}, got {cls.kind!r}")
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise ValueError(f"cls.name: task {cls.name!r} is already registered ({_REGISTRY[cls.name].__qualname__})")
    _REGISTRY[cls.name] = cls
    return cls


def unregister(name: str) -> None:
    """Remove a task from the registry (user-defined tasks, tests)."""
    task_class(name)
    del _REGISTRY[name]


def names(kind: Optional[str] = None) -> List[str]:
    """Registered task names: all (unimanual first, then bimanual) or those of ``kind``."""
    if kind is not None and kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS} or None, got {kind!r}")
    kinds = KINDS if kind is None else (kind,)
    return [n for k in kinds for n, c in _REGISTRY.items() if c.kind == k]


def task_class(name: str) -> Type[Task]:
    """The Task subclass registered as ``name``; unknown names raise ValueError listing the valid ones."""
    if name not in _REGISTRY:
        raise ValueError(f"name: unknown task {name!r}; valid names: {', '.join(names()) or '(none registered)'}")
    return _REGISTRY[name]


def task_id(name: str) -> int:
    """Index of ``name`` in ``names()``."""
    task_class(name)
    return names().index(name)


def make(name: str, seed: int = 0, **kwargs) -> Task:
    """Construct task ``name`` reset at ``seed``. Keyword arguments go to the task (``arm``,
    ``variation``, task-specific options; the Bullet tasks also take ``physics`` (a preset of
    ``sim.PHYSICS_PRESETS``), ``scene_options``, ``executor_options`` and ``grasp_assist``,
    see ``SimTask``)."""
    return task_class(name)(seed=seed, **kwargs)


# Built-in tasks (registration order = task ids). They need energyaction.sim only when constructed.
from . import unimanual, bimanual  # noqa: E402,F401
