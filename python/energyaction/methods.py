"""The evaluated methods: one registry, name -> what the method is built from.

Every part of the package that needs to know a method asks this module: the evaluation's actor
builder (:func:`energyaction.eval.methods.build_actor`), the study's stage-2 needs (a joint policy,
coordination weights, Algorithm 1-2 thresholds), the arm kinds a kind swap loads, the display names
of the tables, the viewer and the recorder.

===================  ==========================================================================
method               what produces the next keypose
===================  ==========================================================================
joint                joint bimanual policy trained from scratch on the bimanual demos
independent          the two fine-tuned arm policies, composed without prior or coordination
                     (``[v_L(c_L); v_R(c_R)]``: the authors' released behaviour)
ecompose             composition with the bimanual prior (docs/design.md §3), no coordination
ecompose_temporal    + coordination guidance with the temporal terms only (vel, acc, jerk, sync)
ecompose_spatial     + coordination guidance with the spatial terms only (ee, joint)
full                 + all six terms, learned adaptive weights, fixed steps
full_alg1            full, Algorithm 1 (steps from the initial energy)
full_alg2            full, Algorithm 2 (early stop)
full[L+R]            full with arm kinds L and R (paper Table 4; e.g. full[ddpm+flow])
===================  ==========================================================================

A user-defined combination (e.g. guidance by the hand-clearance term alone) is one
:func:`register` call; the actor builder, the study and the tables then know it::

    from energyaction import methods
    methods.register(methods.MethodSpec("ecompose_ee", "E-Compose + ee", "guided", terms=("ee",)))
"""
from __future__ import annotations

import re
from dataclasses import dataclass, replace
from typing import Dict, Optional, Tuple

from .energy import ALL_TERMS, SPATIAL_TERMS, TEMPORAL_TERMS, TERM_NAMES

#: Arm policy kinds (checkpoint files ``left_<kind>.pt`` / ``right_<kind>.pt`` of a stage-2 folder).
ARM_KINDS = ("flow", "ddpm", "ddim")
#: What a method samples: the joint policy, the composition of the two arms, or the composition
#: guided by the coordination energy.
FIELDS = ("joint", "composed", "guided")
#: 0: fixed steps; 1: Algorithm 1 (adaptive step count); 2: Algorithm 2 (early stop).
ALGORITHMS = (0, 1, 2)
_KIND_SWAP = re.compile(r"^(?P<base>[a-z_0-9]+)\[(?P<left>[a-z]+)\+(?P<right>[a-z]+)\]$")


@dataclass(frozen=True)
class MethodSpec:
    """One evaluated method.

    name: registry key. label: display name in tables. field: one of :data:`FIELDS`. prior: the
    composition includes the bimanual prior (composed and guided fields; a guided field always
    has it). terms: coordination terms of a guided field (names from ``energy.TERM_NAMES``).
    algorithm: one of :data:`ALGORITHMS` (1-2 need a guided field). kinds: (left, right) arm kinds
    of a kind swap, None: the study's kind for both arms. kind_swappable: ``<name>[L+R]`` is valid.
    """

    name: str
    label: str
    field: str
    prior: bool = True
    terms: Tuple[str, ...] = ()
    algorithm: int = 0
    kinds: Optional[Tuple[str, str]] = None
    kind_swappable: bool = False

    def __post_init__(self):
        if not isinstance(self.name, str) or not re.fullmatch(r"[a-z_0-9]+(\[[a-z]+\+[a-z]+\])?", self.name):
            raise ValueError(f"name: expected lower-case letters, digits and '_' (a kind swap: base[L+R]), "
                             f"got {self.name!r}")
        if self.field not in FIELDS:
            raise ValueError(f"field: expected one of {FIELDS}, got {self.field!r}")
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm: expected one of {ALGORITHMS}, got {self.algorithm!r}")
        terms = tuple(self.terms)
        bad = [t for t in terms if t not in TERM_NAMES]
        if bad or len(set(terms)) != len(terms):
            raise ValueError(f"terms: expected distinct names from {TERM_NAMES}, got {self.terms!r}")
        object.__setattr__(self, "terms", terms)
        if self.field == "guided" and not terms:
            raise ValueError("terms: a guided method needs at least one coordination term")
        if self.field != "guided" and terms:
            raise ValueError(f"terms: only a guided method has coordination terms (field {self.field!r})")
        if self.field == "guided" and not self.prior:
            raise ValueError("prior: a guided field is the composition with the bimanual prior (prior=True)")
        if self.field == "joint" and self.prior:
            object.__setattr__(self, "prior", False)
        if self.algorithm and self.field != "guided":
            raise ValueError(f"algorithm: Algorithms 1-2 run on a guided field, not {self.field!r}")
        if self.kinds is not None:
            kinds = tuple(self.kinds)
            if len(kinds) != 2 or any(k not in ARM_KINDS for k in kinds):
                raise ValueError(f"kinds: expected (left, right) from {ARM_KINDS} or None, got {self.kinds!r}")
            object.__setattr__(self, "kinds", kinds)

    # ------------------------------------------------------------------ what the method needs
    @property
    def needs_joint(self) -> bool:
        """Stage 2 must train the joint policy."""
        return self.field == "joint"

    @property
    def needs_coordination(self) -> bool:
        """Stage 2 must train the coordination weights."""
        return self.field == "guided"

    @property
    def needs_calibration(self) -> bool:
        """Stage 2 must calibrate the Algorithm 1-2 thresholds."""
        return self.algorithm != 0

    @property
    def term_indices(self) -> Tuple[int, ...]:
        """Coordination terms as indices into ``energy.TERM_NAMES``."""
        return tuple(TERM_NAMES.index(t) for t in self.terms)

    @property
    def flow_steps_key(self) -> str:
        """Key of ``energyaction.defaults.FLOW_STEPS`` for the fixed-step count of flow arms."""
        if self.field == "joint":
            return "joint"
        return "composed" if self.prior else "independent"

    def arm_kinds(self, default_kind: str = "flow") -> Tuple[str, str]:
        """(left, right) arm kinds: the swap's, else ``default_kind`` for both arms."""
        if self.kinds is not None:
            return self.kinds
        if default_kind not in ARM_KINDS:
            raise ValueError(f"kind: expected one of {ARM_KINDS}, got {default_kind!r}")
        return default_kind, default_kind


_REGISTRY: Dict[str, MethodSpec] = {}


def register(spec: MethodSpec, replace_existing: bool = False) -> MethodSpec:
    """Add ``spec`` to the registry (table order: registration order); ValueError when the name
    is taken and not ``replace_existing``."""
    if not isinstance(spec, MethodSpec):
        raise ValueError(f"spec: expected a MethodSpec, got {type(spec).__name__}")
    if spec.kinds is not None:
        raise ValueError(f"spec: {spec.name!r} names arm kinds; register the base method with kind_swappable=True")
    if spec.name in _REGISTRY and not replace_existing:
        raise ValueError(f"spec: a method named {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Remove a registered method (KeyError-free: ValueError naming the registered ones)."""
    if name not in _REGISTRY:
        raise ValueError(f"name: no registered method {name!r}; registered: {', '.join(_REGISTRY)}")
    del _REGISTRY[name]


for _spec in (
        MethodSpec("joint", "Joint policy (scratch)", "joint"),
        MethodSpec("independent", "Independent unimanual", "composed", prior=False),
        MethodSpec("ecompose", "E-Compose", "composed"),
        MethodSpec("ecompose_temporal", "E-Compose + temporal", "guided", terms=TEMPORAL_TERMS),
        MethodSpec("ecompose_spatial", "E-Compose + spatial", "guided", terms=SPATIAL_TERMS),
        MethodSpec("full", "EnergyAction (fixed steps)", "guided", terms=ALL_TERMS, kind_swappable=True),
        MethodSpec("full_alg1", "EnergyAction + Alg. 1 (adaptive)", "guided", terms=ALL_TERMS, algorithm=1),
        MethodSpec("full_alg2", "EnergyAction + Alg. 2 (early stop)", "guided", terms=ALL_TERMS, algorithm=2)):
    register(_spec)
del _spec


def names() -> Tuple[str, ...]:
    """Registered method names in table order (kind swaps ``full[L+R]`` are not listed)."""
    return tuple(_REGISTRY)


def describe_valid() -> str:
    swappable = [n for n, s in _REGISTRY.items() if s.kind_swappable]
    swaps = " or " + ", ".join(f"{n}[<L>+<R>]" for n in swappable) + f" with kinds {'|'.join(ARM_KINDS)}" \
        if swappable else ""
    return ", ".join(_REGISTRY) + swaps


def get(name: str, argument: str = "method") -> MethodSpec:
    """The spec of ``name``: a registered method or a kind swap ``<base>[L+R]`` of a swappable one
    (``full[ddpm+flow]``); ValueError naming ``argument`` and the valid ones otherwise."""
    if isinstance(name, str):
        if name in _REGISTRY:
            return _REGISTRY[name]
        m = _KIND_SWAP.match(name)
        if m:
            base = _REGISTRY.get(m.group("base"))
            kinds = (m.group("left"), m.group("right"))
            if base is not None and base.kind_swappable and all(k in ARM_KINDS for k in kinds):
                return replace(base, name=name, label=name, kinds=kinds, kind_swappable=False)
    raise ValueError(f"{argument}: unknown method {name!r}; valid: {describe_valid()}")


def check_method(name: str, argument: str = "methods") -> str:
    """``name`` when it names a method (:func:`get`), else ValueError naming ``argument``."""
    get(name, argument)
    return name


def method_kinds(name: str, default_kind: str = "flow") -> Tuple[str, str]:
    """(left kind, right kind) a method uses: ``full[ddpm+flow]`` → ("ddpm", "flow")."""
    return get(name).arm_kinds(default_kind)


def label(name: str) -> str:
    """Display name of a method (the name itself when it is not registered)."""
    try:
        return get(name).label
    except ValueError:
        return name
