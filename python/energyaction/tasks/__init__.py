"""Task suite: registry, Task base class and the built-in unimanual and bimanual tasks.

>>> import energyaction.tasks as T
>>> T.names("bimanual")[:2]
>>> task = T.make("push_button", seed=3, arm="right")
>>> for step in task.expert():
...     report = task.step(step.action, cartesian=step.cartesian)
>>> task.success()

``task_id`` of a task is its index in ``names()`` (unimanual tasks first, then bimanual, in
registration order).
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
    ``variation``, task-specific options)."""
    return task_class(name)(seed=seed, **kwargs)


# Built-in tasks (registration order = task ids). They need energyaction.sim only when constructed.
from . import unimanual, bimanual  # noqa: E402,F401
