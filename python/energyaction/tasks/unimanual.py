"""Unimanual tasks: performable by either arm (``arm="left"|"right"``, default drawn from the seed).

Objects are placed in front of the active arm, mirrored in y between the two arms; the idle arm
stays at home. Heights are relative to the table top (z = 0).
"""
from __future__ import annotations

from typing import List

import numpy as np

from . import register
from .assets import BROOM, BUTTON, CABINET, DUSTPAN, TRAY
from .geometry import quat_from_axis_angle, quat_multiply, quat_to_matrix, yaw_of
from .poses import closest_symmetric, down, keypose
from .scene_task import HIDDEN, Body, SimTask
from .base import CARTESIAN_MAX_TRANSLATION, ExpertStep

COLORS = {"red": (0.85, 0.1, 0.1, 1.0), "green": (0.1, 0.7, 0.2, 1.0), "blue": (0.1, 0.25, 0.85, 1.0),
          "yellow": (0.9, 0.8, 0.1, 1.0), "purple": (0.55, 0.2, 0.7, 1.0)}

__all__ = ["ReachTarget", "PushButton", "LiftBlock", "OpenDrawer", "PushBox", "COLORS"]


def _yaw_quat(yaw: float) -> np.ndarray:
    return quat_from_axis_angle([0, 0, 1], yaw)


def _grasp_yaw(object_yaw: float, period: float = np.pi / 2, prefer: float = 0.0) -> float:
    """Gripper yaw aligned with an object symmetric under rotations by ``period``, closest to
    ``prefer`` (a top-down gripper at yaw y closes its fingers along (-sin y, cos y))."""
    return float(prefer + (object_yaw - prefer + period / 2) % period - period / 2)


class UnimanualTask(SimTask):
    kind = "unimanual"

    def lateral(self, rng, inward_lo: float, inward_hi: float) -> float:
        """y of a point in front of the active arm, ``inward`` m from its base towards the centre."""
        return self.side() * (self.arm_y() * self.side() - rng.uniform(inward_lo, inward_hi))

    def step_arm(self, pose, *, cartesian=False, label="") -> ExpertStep:
        return ExpertStep(self.compose({self.arm: pose}), cartesian=cartesian, label=label)

    def top_down_pick(self, position, yaw, *, lift=0.2, approach=0.1):
        """pre-grasp above, descend + close, lift (3 keyposes)."""
        p = np.asarray(position, dtype=float)
        q = closest_symmetric(down(yaw), self.tcp(self.arm)[1])
        yield self.step_arm(keypose(p + [0, 0, approach], q, 1.0), label="above")
        yield self.step_arm(keypose(p, q, 0.0), cartesian=True, label="grasp")
        yield self.step_arm(keypose(p + [0, 0, lift], q, 0.0), cartesian=True, label="lift")


def _push_steps(task, body, size, goal):
    """Closed gripper behind ``body`` (seen from ``goal``), push it in a straight line until its
    centre is on ``goal``, lift (4 keyposes)."""
    p = task.position(body)
    d = np.asarray(goal[:2], dtype=float) - p[:2]
    d = np.append(d / np.linalg.norm(d), 0.0)
    q = closest_symmetric(down(np.arctan2(d[1], d[0])), task.tcp(task.arm)[1])  # fingers side by side
    back = 0.5 * np.hypot(size[0], size[1]) + 0.03
    z = np.array([0.0, 0.0, min(0.03, size[2] / 2)])
    start = (p - back * d) * [1, 1, 0]
    end = (np.asarray(goal, dtype=float) - (0.5 * size[0] + 0.012) * d) * [1, 1, 0]
    yield task.step_arm(keypose(start + [0, 0, 0.12], q, 0.0), label="above start")
    yield task.step_arm(keypose(start + z, q, 0.0), cartesian=True, label="lower")
    yield task.step_arm(keypose(end + z, q, 0.0), cartesian=True, label="push")
    yield task.step_arm(keypose(end + [0, 0, 0.15], q, 0.0), cartesian=True, label="lift")


@register
class ReachTarget(UnimanualTask):
    """Move the gripper to a red sphere floating in front of the arm (RLBench reach_target)."""

    name = "reach_target"
    variations = ("red",)
    max_keyposes = 4
    tolerance = 0.03

    def _create(self):
        self.target = self.add_asset("target.urdf", HIDDEN, fixed_base=True, name="target")

    def _place(self, rng):
        self.goal = np.array([rng.uniform(0.35, 0.6), self.lateral(rng, -0.1, 0.25), rng.uniform(0.08, 0.35)])
        self.set_pose(self.target, self.goal)

    def _slots(self):
        return [Body(self.target, "target_zone", (0.04, 0.04, 0.04))]

    def _expert(self):
        q = closest_symmetric(down(0.0), self.tcp(self.arm)[1])
        yield self.step_arm(keypose(self.goal, q, 1.0), label="reach")

    def _success(self):
        return bool(np.linalg.norm(self.tcp(self.arm)[0] - self.goal) < self.tolerance)

    def _instruction(self):
        return f"reach the red target with the {self.arm} arm"


@register
class PushButton(UnimanualTask):
    """Press a button down with the closed gripper (RLBench push_button)."""

    name = "push_button"
    variations = tuple(COLORS)[:3]
    max_keyposes = 5

    def _create(self):
        self.button = self.add_asset("button.urdf", HIDDEN, fixed_base=True, name="button")
        self.cap = self.link(self.button, "cap")

    def _place(self, rng):
        p = np.array([rng.uniform(0.38, 0.6), self.lateral(rng, -0.05, 0.22), 0.0])
        self.set_pose(self.button, p, _yaw_quat(rng.uniform(-np.pi, np.pi)))
        self.set_joint(self.button, "press", BUTTON["travel"])
        self.set_color(self.button, COLORS[self.variations[self.variation]], link=self.cap)

    def pressed(self) -> bool:
        return self.joint(self.button, "press") < BUTTON["travel"] - BUTTON["pressed"]

    def _slots(self):
        return [Body(self.button, "button", (2 * BUTTON["cap_radius"],) * 2 + (BUTTON["cap_height"],), self.cap)]

    def _expert(self):
        top = self.position(self.button, self.cap) + [0, 0, BUTTON["cap_height"]]
        q = closest_symmetric(down(0.0), self.tcp(self.arm)[1])
        yield self.step_arm(keypose(top + [0, 0, 0.06], q, 0.0), label="above")
        # fingertips end 5.4 mm past the TCP: press the cap 10 mm down
        yield self.step_arm(keypose(top + [0, 0, -0.0046], q, 0.0), cartesian=True, label="press")
        yield self.step_arm(keypose(top + [0, 0, 0.08], q, 0.0), cartesian=True, label="release")

    def _success(self):
        return self.pressed()

    def _instruction(self):
        return f"push the {self.variations[self.variation]} button"


@register
class LiftBlock(UnimanualTask):
    """Pick up a block and lift it at least 15 cm (RLBench pick_and_lift)."""

    name = "pick_and_lift_block"
    variations = tuple(COLORS)[:3]
    size = 0.045
    height = 0.15

    def _create(self):
        self.block = self.add_box((self.size,) * 3, HIDDEN, mass=0.1, friction=0.9, name="block")

    def _place(self, rng):
        p = np.array([rng.uniform(0.38, 0.62), self.lateral(rng, -0.08, 0.22), self.size / 2])
        self.set_pose(self.block, p, _yaw_quat(rng.uniform(-np.pi, np.pi)))
        self.set_color(self.block, COLORS[self.variations[self.variation]])

    def _slots(self):
        return [Body(self.block, "block", (self.size,) * 3)]

    def _expert(self):
        p, q = self.pose(self.block)
        grasp = p + [0, 0, -0.002]
        yield from self.top_down_pick(grasp, _grasp_yaw(yaw_of(q)), lift=0.22)

    def _success(self):
        return bool(self.position(self.block)[2] > self.height and self.held(self.arm) == self.block)

    def _instruction(self):
        return f"pick up the {self.variations[self.variation]} block and lift it"


@register
class OpenDrawer(UnimanualTask):
    """Pull a drawer of a chest of drawers open by its handle (RLBench open_drawer)."""

    name = "open_drawer"
    variations = ("bottom", "middle", "top")
    max_keyposes = 6
    open_fraction = 0.7
    cabinet_inward = (0.0, 0.2)  # m from the arm's base line towards the centre

    def _create(self):
        self.cabinet = self.add_asset("cabinet.urdf", HIDDEN, fixed_base=True, name="cabinet")
        self.drawers = [self.link(self.cabinet, f"drawer_{k}") for k in range(CABINET["drawers"])]

    def _place(self, rng):
        self.yaw = rng.uniform(-0.15, 0.15)
        front_x = rng.uniform(0.62, 0.68)
        y = self.lateral(rng, *self.cabinet_inward)
        R = quat_to_matrix(_yaw_quat(self.yaw))
        center = np.array([front_x, y, 0.0]) + R @ np.array([CABINET["depth"] / 2, 0.0, 0.0])
        self.set_pose(self.cabinet, center, _yaw_quat(self.yaw))
        for k in range(CABINET["drawers"]):
            self.set_joint(self.cabinet, f"slide_{k}", 0.0)

    def handle_position(self, k: int) -> np.ndarray:
        """World centre of drawer k's handle bar."""
        d = CABINET
        h = d["drawer_height"]
        box_d = d["depth"] - d["wall"] - 0.02
        local = np.array([-box_d / 2 - 0.012 - d["handle_standoff"] + d["handle_thickness"] / 2, 0.0,
                          (h - 0.01) / 2 - 0.001])
        p, q = self.pose(self.cabinet, self.drawers[k])
        return p + quat_to_matrix(q) @ local

    def opening(self, k: int) -> float:
        return self.joint(self.cabinet, f"slide_{k}")

    def _slots(self):
        k = self.variation
        return [Body(self.cabinet, "drawer_handle", (0.016, 0.016, CABINET["handle_length"]), self.drawers[k]),
                Body(self.cabinet, "drawer", (CABINET["depth"], CABINET["width"], CABINET["drawer_height"]),
                     self.drawers[k])]

    def _expert(self):
        k = self.variation
        handle = self.handle_position(k)
        out = quat_to_matrix(_yaw_quat(self.yaw)) @ np.array([-1.0, 0.0, 0.0])  # pull direction
        pull = 0.8 * CABINET["travel"]
        q = self.orient(self.arm, [handle + 0.1 * out, handle, handle + pull * out], self.side_grasps(self.yaw))
        yield self.step_arm(keypose(handle + 0.1 * out, q, 1.0), label="pre-grasp")
        yield self.step_arm(keypose(handle, q, 0.0), cartesian=True, label="grasp handle")
        yield self.step_arm(keypose(handle + pull * out, q, 0.0), cartesian=True, label="pull")
        yield self.step_arm(keypose(handle + pull * out, q, 1.0), label="release")
        yield self.step_arm(keypose(handle + (pull + 0.08) * out, q, 1.0), cartesian=True, label="retreat")

    def _success(self):
        return self.opening(self.variation) > self.open_fraction * CABINET["travel"]

    def _instruction(self):
        return f"open the {self.variations[self.variation]} drawer"


@register
class PushBox(UnimanualTask):
    """Push a box across the table into a target zone with the closed gripper."""

    name = "push_box"
    variations = ("green zone",)
    size = (0.08, 0.08, 0.06)
    zone = 0.12

    def _create(self):
        self.box = self.add_box(self.size, HIDDEN, mass=0.3, friction=0.5, rgba=(0.8, 0.5, 0.2, 1.0), name="box")
        self.target = self.add_asset("zone.urdf", HIDDEN, fixed_base=True, name="zone")

    def _place(self, rng):
        start = np.array([rng.uniform(0.35, 0.45), self.lateral(rng, 0.0, 0.2), self.size[2] / 2])
        heading = rng.uniform(-0.5, 0.5)
        dist = rng.uniform(0.15, 0.22)
        self.goal = start + dist * np.array([np.cos(heading), np.sin(heading), 0.0])
        self.goal[2] = 0.0
        self.set_pose(self.box, start, _yaw_quat(heading + rng.uniform(-0.2, 0.2)))
        self.set_pose(self.target, self.goal)

    def in_zone(self) -> bool:
        d = self.position(self.box)[:2] - self.goal[:2]
        return bool(np.all(np.abs(d) < self.zone / 2))

    def _slots(self):
        return [Body(self.box, "box", self.size), Body(self.target, "target_zone", (self.zone, self.zone, 0.002))]

    def _expert(self):
        yield from _push_steps(self, self.box, self.size, self.goal)

    def _success(self):
        return self.in_zone()

    def _instruction(self):
        return "push the box into the green zone"


def _place_steps(task, position, q, *, approach=0.12, release_lift=0.1):
    """Carry a held object above ``position`` (TCP), lower, open, retreat (4 keyposes)."""
    p = np.asarray(position, dtype=float)
    yield task.step_arm(keypose(p + [0, 0, approach], q, 0.0), label="carry above")
    yield task.step_arm(keypose(p, q, 0.0), cartesian=True, label="lower")
    yield task.step_arm(keypose(p, q, 1.0), label="release")
    yield task.step_arm(keypose(p + [0, 0, release_lift], q, 1.0), cartesian=True, label="retreat")


@register
class PickUpCup(UnimanualTask):
    """Two cups; pick up the one of the named colour (RLBench pick_up_cup)."""

    name = "pick_up_cup"
    variations = ("red", "green", "blue")
    radius, height = 0.032, 0.09
    lift = 0.1

    def _create(self):
        self.cups = [self.add_cylinder(self.radius, self.height, HIDDEN, mass=0.1, friction=0.9, name=f"cup_{k}")
                     for k in range(2)]

    def _place(self, rng):
        target_color = self.variations[self.variation]
        other = [c for c in self.variations if c != target_color][int(rng.integers(2))]
        c = np.array([rng.uniform(0.42, 0.56), self.lateral(rng, 0.0, 0.15)])
        ang = rng.uniform(-np.pi, np.pi)
        off = 0.09 * np.array([np.cos(ang), np.sin(ang)])
        for b, xy, col in zip(self.cups, (c + off, c - off), (target_color, other)):
            self.set_pose(b, np.append(xy, self.height / 2))
            self.set_color(b, COLORS[col])

    def _slots(self):
        size = (2 * self.radius, 2 * self.radius, self.height)
        return [Body(self.cups[0], "cup", size), Body(self.cups[1], "cup", size)]

    def _expert(self):
        p = self.position(self.cups[0])
        other = self.position(self.cups[1])
        d = other[:2] - p[:2]
        # fingers close perpendicular to the line between the cups (away from the other cup)
        yaw = _grasp_yaw(np.arctan2(d[1], d[0]), np.pi)
        yield from self.top_down_pick(p + [0, 0, 0.02], yaw, lift=0.16)

    def _success(self):
        cup = self.cups[0]
        return bool(self.position(cup)[2] > self.height / 2 + self.lift and self.held(self.arm) == cup)

    def _instruction(self):
        return f"pick up the {self.variations[self.variation]} cup"


@register
class LiftBall(UnimanualTask):
    """Pick up a small ball and lift it at least 15 cm."""

    name = "lift_ball"
    variations = ("ball",)
    radius = 0.028
    height = 0.15

    def _create(self):
        self.ball = self.add_sphere(self.radius, HIDDEN, mass=0.05, friction=1.0, rgba=(0.9, 0.4, 0.1, 1.0),
                                    name="ball")

    def _place(self, rng):
        self.set_pose(self.ball, [rng.uniform(0.38, 0.6), self.lateral(rng, -0.08, 0.22), self.radius])

    def _slots(self):
        return [Body(self.ball, "ball", (2 * self.radius,) * 3)]

    def _expert(self):
        p = self.position(self.ball)
        yield from self.top_down_pick(p + [0, 0, -0.004], 0.0, lift=0.22)

    def _success(self):
        return bool(self.position(self.ball)[2] > self.height and self.held(self.arm) == self.ball)

    def _instruction(self):
        return "lift the ball"


@register
class SlideBlockToTarget(UnimanualTask):
    """Slide a block sideways across the table onto a target zone (RLBench slide_block_to_target)."""

    name = "slide_block_to_target"
    variations = ("green zone",)
    size = 0.05
    zone = 0.1

    def _create(self):
        self.block = self.add_box((self.size,) * 3, HIDDEN, mass=0.15, friction=0.5, rgba=(0.1, 0.25, 0.85, 1.0),
                                  name="block")
        self.target = self.add_asset("zone.urdf", HIDDEN, fixed_base=True, name="zone")

    def _place(self, rng):
        x = rng.uniform(0.4, 0.55)
        y = self.lateral(rng, -0.05, 0.05)
        self.start = np.array([x, y, self.size / 2])
        self.goal = np.array([x + rng.uniform(-0.05, 0.05), y - self.side() * rng.uniform(0.15, 0.22), 0.0])
        self.set_pose(self.block, self.start, _yaw_quat(rng.uniform(-0.3, 0.3)))
        self.set_pose(self.target, self.goal)

    def in_zone(self) -> bool:
        d = self.position(self.block)[:2] - self.goal[:2]
        return bool(np.all(np.abs(d) < self.zone / 2))

    def _slots(self):
        return [Body(self.block, "block", (self.size,) * 3),
                Body(self.target, "target_zone", (self.zone, self.zone, 0.002))]

    def _expert(self):
        yield from _push_steps(self, self.block, (self.size,) * 3, self.goal)

    def _success(self):
        return self.in_zone()

    def _instruction(self):
        return "slide the block onto the green target"


@register
class CloseDrawer(OpenDrawer):
    """Push an open drawer shut (RLBench close_drawer)."""

    name = "close_drawer"
    closed_below = 0.03

    def _place(self, rng):
        super()._place(rng)
        self.set_joint(self.cabinet, f"slide_{self.variation}", rng.uniform(0.14, 0.2))

    def _expert(self):
        k = self.variation
        handle = self.handle_position(k)
        R = quat_to_matrix(_yaw_quat(self.yaw))
        out = R @ np.array([-1.0, 0.0, 0.0])
        # Push the front panel beside the handle with the closed gripper (horizontal approach).
        panel = handle - out * (CABINET["handle_standoff"] - CABINET["handle_thickness"] / 2) \
            + R @ np.array([0.0, 0.07, 0.0])
        tip = 0.0054
        start = panel + out * (0.08 + tip)
        end = panel + out * (tip + 0.005) - out * (self.opening(k) + 0.01)
        q = self.orient(self.arm, [start + [0, 0, 0.1], start, end], self.side_grasps(self.yaw),
                        fallback=self.side_grasps(self.yaw, pitches=(0.0, 0.3, 0.6, 0.8), yaws=(-0.25, 0.25)))
        yield self.step_arm(keypose(start + [0, 0, 0.1], q, 0.0), label="above the front")
        yield self.step_arm(keypose(start, q, 0.0), cartesian=True, label="in front of drawer")
        if np.linalg.norm(end - start) > CARTESIAN_MAX_TRANSLATION:   # a wide-open drawer: push in two
            yield self.step_arm(keypose((start + end) / 2, q, 0.0), cartesian=True, label="push halfway")
        yield self.step_arm(keypose(end, q, 0.0), cartesian=True, label="push shut")
        retreat = panel + out * 0.12
        if np.linalg.norm(retreat - end) > CARTESIAN_MAX_TRANSLATION:  # straight back off the panel first
            yield self.step_arm(keypose((end + retreat) / 2, q, 0.0), cartesian=True, label="back off")
        yield self.step_arm(keypose(retreat, q, 0.0), cartesian=True, label="retreat")

    def _success(self):
        return self.opening(self.variation) < self.closed_below

    def _instruction(self):
        return f"close the {self.variations[self.variation]} drawer"


@register
class StackBlocks(UnimanualTask):
    """Put the red block on top of the green block."""

    name = "stack_blocks"
    variations = ("red on green",)
    size = 0.045
    max_keyposes = 8

    def _create(self):
        self.top = self.add_box((self.size,) * 3, HIDDEN, mass=0.1, friction=0.9, rgba=COLORS["red"], name="top")
        self.bottom = self.add_box((self.size,) * 3, HIDDEN, mass=0.2, friction=0.9, rgba=COLORS["green"],
                                   name="bottom")

    def _place(self, rng):
        c = np.array([rng.uniform(0.42, 0.55), self.lateral(rng, -0.02, 0.16)])
        ang = rng.uniform(-np.pi, np.pi)
        off = rng.uniform(0.07, 0.1) * np.array([np.cos(ang), np.sin(ang)])
        self.set_pose(self.top, np.append(c + off, self.size / 2), _yaw_quat(rng.uniform(-np.pi, np.pi)))
        self.set_pose(self.bottom, np.append(c - off, self.size / 2), _yaw_quat(rng.uniform(-np.pi, np.pi)))

    def _slots(self):
        return [Body(self.top, "block", (self.size,) * 3), Body(self.bottom, "block", (self.size,) * 3)]

    def _expert(self):
        p, q = self.pose(self.top)
        steps = list(self.top_down_pick(p + [0, 0, -0.002], _grasp_yaw(yaw_of(q)), lift=0.12))
        for s in steps:
            yield s
        pb, qb = self.pose(self.bottom)
        qt = self.tcp(self.arm)[1]
        # keep the held block's yaw aligned with the bottom one (multiple of 90 degrees)
        turn = _grasp_yaw(yaw_of(qb) - yaw_of(self.pose(self.top)[1]))
        q_place = quat_multiply(quat_from_axis_angle([0, 0, 1], turn), qt)
        target = pb + [0, 0, self.size + 0.003 - 0.002]
        yield from _place_steps(self, target, q_place, approach=0.08)

    def _success(self):
        pt, pb = self.position(self.top), self.position(self.bottom)
        on = np.linalg.norm(pt[:2] - pb[:2]) < self.size / 2 and abs(pt[2] - pb[2] - self.size) < 0.01
        return bool(on and self.top not in self.touching(self.arm))

    def _instruction(self):
        return "stack the red block on the green block"


@register
class PlaceItemOnPlate(UnimanualTask):
    """Put a block onto a plate."""

    name = "place_item_on_plate"
    variations = ("red item",)
    size = 0.04
    plate_radius, plate_height = 0.09, 0.012
    max_keyposes = 8

    def _create(self):
        self.item = self.add_box((self.size,) * 3, HIDDEN, mass=0.08, friction=0.9, rgba=COLORS["red"], name="item")
        self.plate = self.add_cylinder(self.plate_radius, self.plate_height, HIDDEN, mass=0.4, friction=0.6,
                                       rgba=(0.95, 0.95, 0.92, 1.0), name="plate")

    def _place(self, rng):
        c = np.array([rng.uniform(0.45, 0.55), self.lateral(rng, 0.0, 0.12)])
        ang = rng.uniform(-np.pi, np.pi)
        off = np.array([np.cos(ang), np.sin(ang)])
        self.set_pose(self.plate, np.append(c + 0.1 * off, self.plate_height / 2))
        self.set_pose(self.item, np.append(c - 0.08 * off, self.size / 2), _yaw_quat(rng.uniform(-np.pi, np.pi)))

    def _slots(self):
        return [Body(self.item, "item", (self.size,) * 3),
                Body(self.plate, "plate", (2 * self.plate_radius,) * 2 + (self.plate_height,))]

    def _expert(self):
        p, q = self.pose(self.item)
        yield from self.top_down_pick(p + [0, 0, -0.002], _grasp_yaw(yaw_of(q)), lift=0.1)
        pp = self.position(self.plate)
        target = pp + [0, 0, self.plate_height / 2 + self.size / 2 + 0.002]
        yield from _place_steps(self, target, self.tcp(self.arm)[1], approach=0.08)

    def _success(self):
        pi, pp = self.position(self.item), self.position(self.plate)
        on = np.linalg.norm(pi[:2] - pp[:2]) < self.plate_radius - 0.01 and pi[2] > pp[2] + self.plate_height / 2
        return bool(on and self.item not in self.touching(self.arm))

    def _instruction(self):
        return "place the item on the plate"


@register
class TakeItemOutOfTray(UnimanualTask):
    """Take a block out of a tray and put it down on the table beside it."""

    name = "take_item_out_of_tray"
    variations = ("item",)
    size = 0.04
    max_keyposes = 8

    def _create(self):
        self.item = self.add_box((self.size,) * 3, HIDDEN, mass=0.08, friction=0.9, rgba=COLORS["yellow"], name="item")
        self.tray = self.add_asset("tray.urdf", HIDDEN, name="tray")

    def _place(self, rng):
        c = np.array([rng.uniform(0.45, 0.55), self.lateral(rng, 0.05, 0.15), 0.0])
        yaw = rng.uniform(-0.3, 0.3)
        self.set_pose(self.tray, c, _yaw_quat(yaw))
        R = quat_to_matrix(_yaw_quat(yaw))
        local = np.array([rng.uniform(-0.04, 0.04), rng.uniform(-0.1, 0.1), TRAY["plate"] + self.size / 2 + 0.001])
        self.set_pose(self.item, c + R @ local, _yaw_quat(yaw + rng.uniform(-0.5, 0.5)))

    def in_tray(self) -> bool:
        p, q = self.pose(self.tray)
        local = quat_to_matrix(q).T @ (self.position(self.item) - p)
        return bool(abs(local[0]) < TRAY["depth"] / 2 and abs(local[1]) < TRAY["width"] / 2)

    def _slots(self):
        return [Body(self.item, "item", (self.size,) * 3),
                Body(self.tray, "tray", (TRAY["depth"], TRAY["width"], TRAY["rim_height"]))]

    def _expert(self):
        p, q = self.pose(self.item)
        yield from self.top_down_pick(p + [0, 0, -0.002], _grasp_yaw(yaw_of(q)), lift=0.1)
        pt, qt = self.pose(self.tray)
        outward = quat_to_matrix(qt) @ np.array([-1.0, 0.0, 0.0])  # in front of the tray (towards the robot)
        target = pt + outward * (TRAY["depth"] / 2 + 0.06) + [0, 0, self.size / 2]
        yield from _place_steps(self, target, self.tcp(self.arm)[1], approach=0.1)

    def _success(self):
        p = self.position(self.item)
        return bool(not self.in_tray() and p[2] < self.size and self.item not in self.touching(self.arm))

    def _instruction(self):
        return "take the item out of the tray"


def _drawer_interior(task, k: int) -> np.ndarray:
    """World point 2.5 cm above the bottom of drawer k, in the part pulled out of the cabinet, kept
    7 cm clear of the cabinet front (the handle of the drawer above sticks out 4 cm)."""
    d = CABINET
    box_d = d["depth"] - d["wall"] - 0.02
    pulled = max(task.opening(k), 0.1)
    local = np.array([-box_d / 2 + (0.012 + pulled - 0.07) / 2, 0.0, 0.006 + 0.025])
    p, q = task.pose(task.cabinet, task.drawers[k])
    return p + quat_to_matrix(q) @ local


def _inside_drawer(task, body: int, k: int, size: float) -> bool:
    d = CABINET
    box_d = d["depth"] - d["wall"] - 0.02
    inner_w = d["width"] - 2 * d["wall"] - 0.006
    p, q = task.pose(task.cabinet, task.drawers[k])
    local = quat_to_matrix(q).T @ (task.position(body) - p)
    return bool(abs(local[0]) < box_d / 2 and abs(local[1]) < inner_w / 2 and 0.0 < local[2] < 0.006 + size)


@register
class PutItemInDrawer(OpenDrawer):
    """A drawer is open; put the block into it (RLBench put_item_in_drawer, drawer pre-opened)."""

    name = "put_item_in_drawer"
    size = 0.04
    max_keyposes = 8

    def _create(self):
        super()._create()
        self.item = self.add_box((self.size,) * 3, HIDDEN, mass=0.08, friction=0.9, rgba=COLORS["yellow"], name="item")

    cabinet_inward = (-0.17, -0.1)  # outwards of the arm: its path to the item stays clear of the drawer

    def _place(self, rng):
        super()._place(rng)
        self.set_joint(self.cabinet, f"slide_{self.variation}", rng.uniform(0.17, 0.21))
        # item on the table clear of the pulled-out drawer, towards the robots' centre line
        c = self.position(self.cabinet)
        p = np.array([rng.uniform(0.4, 0.48), c[1] - self.side() * rng.uniform(0.33, 0.36), self.size / 2])
        self.set_pose(self.item, p, _yaw_quat(rng.uniform(-np.pi, np.pi)))

    def _slots(self):
        return [Body(self.item, "item", (self.size,) * 3)] + super()._slots()[::-1]

    def _expert(self):
        p, q = self.pose(self.item)
        # fingers closing along x: the hand's long side stays clear of the drawer beside the item
        yaw = _grasp_yaw(yaw_of(q), prefer=np.pi / 2)
        yield from self.top_down_pick(p + [0, 0, -0.002], yaw, lift=0.38, approach=0.4)
        target = _drawer_interior(self, self.variation)
        q_place = closest_symmetric(down(self.yaw), self.tcp(self.arm)[1])
        # carry at a fixed height over the cabinet, then descend straight into the drawer
        yield from _place_steps(self, target, q_place, approach=max(0.1, 0.43 - target[2]), release_lift=0.12)

    def _success(self):
        return _inside_drawer(self, self.item, self.variation, self.size) and self.item not in self.touching(self.arm)

    def _instruction(self):
        return f"put the item in the {self.variations[self.variation]} drawer"


class _Sweep:
    """Shared geometry of the sweeping tasks: broom (handle along its x, head at +x), dustpan open
    towards its -x, five dirt cubes."""

    dirt_size = 0.015
    num_dirt = 5

    def create_sweep_bodies(self):
        self.broom = self.add_asset("broom.urdf", HIDDEN, name="broom")
        self.dustpan = self.add_asset("dustpan.urdf", HIDDEN, name="dustpan")
        self.dirt = [self.add_box((self.dirt_size,) * 3, HIDDEN, mass=0.004, friction=0.4, rgba=(0.35, 0.25, 0.15, 1.0),
                                  name=f"dirt_{k}") for k in range(self.num_dirt)]

    def place_dirt(self, rng, center, direction):
        """Scatter the dirt in a 6 x 10 cm patch centred at ``center`` (world xy); ``direction`` = the
        sweep direction (unit xy): the patch is 6 cm deep along it."""
        d = np.append(direction, 0.0)
        lateral = np.array([-d[1], d[0], 0.0])
        cells = [(i, j) for i in range(2) for j in range(4)]
        for k, idx in enumerate(rng.permutation(len(cells))[:self.num_dirt]):
            i, j = cells[idx]
            along = -0.015 + 0.03 * i + rng.uniform(-0.005, 0.005)
            across = -0.0375 + 0.025 * j + rng.uniform(-0.004, 0.004)
            p = np.append(center, 0.0) + along * d + across * lateral + [0, 0, self.dirt_size / 2]
            self.set_pose(self.dirt[k], p, _yaw_quat(rng.uniform(-np.pi, np.pi)))

    def dirt_in_pan(self) -> List[bool]:
        d = DUSTPAN
        p, q = self.pose(self.dustpan)
        R = quat_to_matrix(q)
        out = []
        for b in self.dirt:
            local = R.T @ (self.position(b) - p)
            out.append(bool(-d["depth"] / 2 < local[0] < d["depth"] / 2 - d["wall"]
                            and abs(local[1]) < d["width"] / 2 - d["wall"] and local[2] < 0.03))
        return out

    def sweep_slots(self):
        d, b = DUSTPAN, BROOM
        return ([Body(self.broom, "broom", (b["handle_length"] + b["head"][0], b["head"][1], b["head"][2])),
                 Body(self.dustpan, "dustpan", (d["depth"], d["width"], d["wall_height"]))]
                + [Body(k, "dirt", (self.dirt_size,) * 3) for k in self.dirt])

    def sweep_steps(self, arm, compose):
        """Keyposes of ``arm``: pick the broom by the middle of its handle, put its head behind the
        dirt, push the dirt into the dustpan, lift the broom. ``compose(arm_pose)`` -> ExpertStep args."""
        b = BROOM
        p, q = self.pose(self.broom)
        R = quat_to_matrix(q)
        axis = R[:, 0]  # handle -> head
        yaw = np.arctan2(axis[1], axis[0])
        grip_z = b["head"][2] / 2 + 0.004
        grip_along = 0.05  # grasp 5 cm from the handle's middle towards the head (near the centre of mass)
        grasp = (p + grip_along * axis) * [1, 1, 0] + [0, 0, grip_z]
        pd, qd = self.pose(self.dustpan)
        into = quat_to_matrix(qd)[:, 0]  # the pan's +x: from its opening to its back wall
        dirt = np.array([self.position(k) for k in self.dirt])
        behind = float(np.min((dirt - pd) @ into)) - 0.03 - b["head"][0] / 2  # head centre before the dirt
        lateral = float(np.mean((dirt - pd) @ np.array([-into[1], into[0], 0.0])))
        side = np.array([-into[1], into[0], 0.0])
        head_start = pd + behind * into + lateral * side
        head_end = pd + (-DUSTPAN["depth"] / 2 + 0.05 - b["head"][0] / 2) * into
        sweep_yaw = np.arctan2(into[1], into[0])
        qg = self.orient(arm, [grasp + [0, 0, 0.1], grasp], [down(yaw)])
        # the broom turns with the gripper: keep the grasp's relation, turn by the sweep heading error
        q_sweep = quat_multiply(quat_from_axis_angle([0, 0, 1], sweep_yaw - yaw), qg)
        reach = (b["handle_length"] / 2 + b["head"][0] / 2 - grip_along) * np.array([np.cos(sweep_yaw),
                                                                                      np.sin(sweep_yaw), 0.0])
        z_sweep = np.array([0, 0, grip_z + 0.007])  # head 7 mm up: clears the pan's ramp and floor
        start = head_start * [1, 1, 0] - reach + z_sweep
        end = head_end * [1, 1, 0] - reach + z_sweep
        yield compose(keypose(grasp + [0, 0, 0.1], qg, 1.0), False, "above broom")
        yield compose(keypose(grasp, qg, 0.0), True, "grasp broom")
        yield compose(keypose(grasp + [0, 0, 0.05], qg, 0.0), True, "lift broom")
        yield compose(keypose(start + [0, 0, 0.05], q_sweep, 0.0), False, "broom above the dirt")
        yield compose(keypose(start, q_sweep, 0.0), True, "lower broom")
        yield compose(keypose(end, q_sweep, 0.0), True, "sweep")
        yield compose(keypose(end + [0, 0, 0.08], q_sweep, 0.0), True, "lift broom")


@register
class SweepToDustpan(_Sweep, UnimanualTask):
    """Pick up the broom and sweep the five dirt pieces into the dustpan (RLBench sweep_to_dustpan)."""

    name = "sweep_to_dustpan"
    variations = ("dirt",)
    max_keyposes = 10

    def _create(self):
        self.create_sweep_bodies()

    def _place(self, rng):
        pan = np.array([rng.uniform(0.64, 0.68), self.lateral(rng, 0.0, 0.1), 0.0])
        self.set_pose(self.dustpan, pan)
        self.place_dirt(rng, pan[:2] + [-(DUSTPAN["depth"] / 2 + DUSTPAN["ramp"] + 0.06 + rng.uniform(0.0, 0.03)),
                                        rng.uniform(-0.02, 0.02)], np.array([1.0, 0.0]))
        broom_y = pan[1] - self.side() * rng.uniform(0.17, 0.2)
        self.set_pose(self.broom, [rng.uniform(0.36, 0.4), broom_y, 0.0], _yaw_quat(rng.uniform(-0.2, 0.2)))

    def _slots(self):
        return self.sweep_slots()

    def _expert(self):
        yield from self.sweep_steps(self.arm, lambda pose, cart, label: self.step_arm(pose, cartesian=cart,
                                                                                          label=label))

    def _success(self):
        return all(self.dirt_in_pan())

    def _instruction(self):
        return "sweep the dirt into the dustpan"
