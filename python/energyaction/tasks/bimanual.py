"""Bimanual tasks: analogues of the 13 RLBench2 (PerAct2) tasks on our table (top at z = 0).

Success heights are RLBench2's, made relative to our table top (theirs is at z = 0.752 m).
"""
from __future__ import annotations

import itertools

import numpy as np

from . import register
from .assets import BOTTLE, BUTTON, CABINET, FRIDGE, LAPTOP, OVEN, OVEN_TRAY, ROPE, TRAY
from .base import ARMS
from .base import ExpertStep
from .geometry import quat_from_axis_angle, quat_multiply, quat_to_matrix, yaw_of
from .poses import closest_symmetric, down, horizontal, keypose
from .scene_task import Body, SimTask
from .unimanual import COLORS, HIDDEN, OpenDrawer, _drawer_interior, _grasp_yaw, _inside_drawer, _yaw_quat

__all__ = ["DualPushButtons", "CoordinatedLiftBall", "CoordinatedPushBox", "HandoverItemEasy", "HandoverItem"]


class BimanualTask(SimTask):
    kind = "bimanual"

    def both(self, left, right, *, cartesian=False, label="") -> ExpertStep:
        poses = {}
        if left is not None:
            poses["left"] = left
        if right is not None:
            poses["right"] = right
        return ExpertStep(self.compose(poses), cartesian=cartesian, label=label)

    def q_near(self, arm, quat):
        return closest_symmetric(quat, self.tcp(arm)[1])


@register
class DualPushButtons(BimanualTask):
    """Three coloured buttons in a row; press the two named ones at once, one per arm."""

    name = "dual_push_buttons"
    PAIRS = tuple(itertools.combinations(("red", "green", "blue"), 2))
    variations = tuple(f"{a} and {b}" for a, b in PAIRS)
    max_keyposes = 5

    def _create(self):
        self.buttons = [self.add_asset("button.urdf", HIDDEN, fixed_base=True, name=f"button_{k}") for k in range(3)]
        self.caps = [self.link(b, "cap") for b in self.buttons]

    def _place(self, rng):
        self.colors = [("red", "green", "blue")[i] for i in rng.permutation(3)]
        x0 = rng.uniform(0.42, 0.52)
        for k, (b, y) in enumerate(zip(self.buttons, (0.22, 0.0, -0.22))):
            p = np.array([x0 + rng.uniform(-0.04, 0.04), y + rng.uniform(-0.03, 0.03), 0.0])
            self.set_pose(b, p, _yaw_quat(rng.uniform(-np.pi, np.pi)))
            self.set_joint(b, "press", BUTTON["travel"])
            self.set_color(b, COLORS[self.colors[k]], link=self.caps[k])

    def targets(self):
        """Indices of the two target buttons, the left arm's (larger y) first."""
        idx = [self.colors.index(c) for c in self.PAIRS[self.variation]]
        return sorted(idx, key=lambda i: -self.position(self.buttons[i])[1])

    def pressed(self, k: int) -> bool:
        return self.joint(self.buttons[k], "press") < BUTTON["travel"] - BUTTON["pressed"]

    def _slots(self):
        order = self.targets() + [k for k in range(3) if k not in self.targets()]
        size = (2 * BUTTON["cap_radius"],) * 2 + (BUTTON["cap_height"],)
        return [Body(self.buttons[k], "button", size, self.caps[k]) for k in order]

    def _expert(self):
        tops = [self.position(self.buttons[k], self.caps[k]) + [0, 0, BUTTON["cap_height"]] for k in self.targets()]
        # the hand's long side along x keeps neighbouring hands apart
        ql = self.orient("left", [tops[0] + [0, 0, 0.06], tops[0]], [down(np.pi / 2), down(0.0)])
        qr = self.orient("right", [tops[1] + [0, 0, 0.06], tops[1]], [down(np.pi / 2), down(0.0)])
        yield self.both(keypose(tops[0] + [0, 0, 0.06], ql, 0.0), keypose(tops[1] + [0, 0, 0.06], qr, 0.0),
                        label="above")
        yield self.both(keypose(tops[0] + [0, 0, -0.0046], ql, 0.0), keypose(tops[1] + [0, 0, -0.0046], qr, 0.0),
                        cartesian=True, label="press")
        yield self.both(keypose(tops[0] + [0, 0, 0.08], ql, 0.0), keypose(tops[1] + [0, 0, 0.08], qr, 0.0),
                        cartesian=True, label="release")

    def _success(self):
        return all(self.pressed(k) for k in self.targets())

    def _instruction(self):
        a, b = self.PAIRS[self.variation]
        return f"push the {a} and the {b} button"


@register
class CoordinatedLiftBall(BimanualTask):
    """Squeeze a large ball between the two grippers and lift it (RLBench2: ball z >= 0.95, i.e.
    its centre 0.2 m above the table)."""

    name = "coordinated_lift_ball"
    variations = ("ball",)
    radius = 0.09
    height = 0.2
    max_keyposes = 5
    executor = {"blocked_force": 1e4}

    def _create(self):
        self.ball = self.add_sphere(self.radius, HIDDEN, mass=0.15, friction=1.0, rgba=(0.9, 0.4, 0.1, 1.0),
                                    name="ball")

    def _place(self, rng):
        p = np.array([rng.uniform(0.45, 0.55), rng.uniform(-0.05, 0.05), self.radius])
        self.set_pose(self.ball, p)

    def _slots(self):
        return [Body(self.ball, "ball", (2 * self.radius,) * 3)]

    def _expert(self):
        c = self.position(self.ball)
        ql = self.q_near("left", horizontal(-np.pi / 2))   # left approaches towards -y
        qr = self.q_near("right", horizontal(np.pi / 2))
        r = self.radius
        z = np.array([0, 0, 0])
        yl, yr = np.array([0, 1.0, 0]), np.array([0, -1.0, 0])
        tip = 0.0054  # fingertip end beyond the TCP
        yield self.both(keypose(c + yl * (r + 0.08) + z, ql, 0.0), keypose(c + yr * (r + 0.08) + z, qr, 0.0),
                        label="beside")
        squeeze = r + tip - 0.012
        yield self.both(keypose(c + yl * squeeze, ql, 0.0), keypose(c + yr * squeeze, qr, 0.0), cartesian=True,
                        label="squeeze")
        up = np.array([0, 0, self.height + 0.06])
        yield self.both(keypose(c + yl * squeeze + up, ql, 0.0), keypose(c + yr * squeeze + up, qr, 0.0),
                        cartesian=True, label="lift")

    def _success(self):
        return bool(self.position(self.ball)[2] >= self.height)

    def _instruction(self):
        return "lift the ball with both arms"


@register
class CoordinatedPushBox(BimanualTask):
    """Push a long heavy box with both grippers into the target area."""

    name = "coordinated_push_box"
    variations = ("green area",)
    size = (0.12, 0.4, 0.1)
    zone = (0.2, 0.3)
    max_keyposes = 6

    def _create(self):
        self.box = self.add_box(self.size, HIDDEN, mass=1.0, friction=0.5, rgba=(0.3, 0.5, 0.8, 1.0), name="box")
        self.target = self.add_asset("zone_large.urdf", HIDDEN, fixed_base=True, name="zone")

    def _place(self, rng):
        start = np.array([rng.uniform(0.34, 0.42), rng.uniform(-0.05, 0.05), self.size[2] / 2])
        self.set_pose(self.box, start, _yaw_quat(rng.uniform(-0.1, 0.1)))
        self.goal = np.array([start[0] + rng.uniform(0.2, 0.25), start[1] + rng.uniform(-0.04, 0.04), 0.0])
        self.set_pose(self.target, self.goal)

    def in_zone(self) -> bool:
        d = self.position(self.box)[:2] - self.goal[:2]
        return bool(abs(d[0]) < self.zone[0] / 2 and abs(d[1]) < self.zone[1] / 2)

    def _slots(self):
        return [Body(self.box, "box", self.size), Body(self.target, "target_zone", self.zone + (0.002,))]

    def _expert(self):
        p, q = self.pose(self.box)
        R = quat_to_matrix(q)
        back = R @ np.array([-1.0, 0, 0])
        along = R @ np.array([0, 1.0, 0])
        ql = self.q_near("left", down(0.0))
        qr = self.q_near("right", down(0.0))
        h = np.array([0, 0, 0.04 - p[2]])
        left = p + back * (self.size[0] / 2 + 0.03) + along * 0.12 + h
        right = p + back * (self.size[0] / 2 + 0.03) - along * 0.12 + h
        push = np.array([self.goal[0] - p[0], self.goal[1] - p[1], 0.0]) + back * -0.02
        up = np.array([0, 0, 0.12])
        yield self.both(keypose(left + up, ql, 0.0), keypose(right + up, qr, 0.0), label="above")
        yield self.both(keypose(left, ql, 0.0), keypose(right, qr, 0.0), cartesian=True, label="lower")
        yield self.both(keypose(left + push, ql, 0.0), keypose(right + push, qr, 0.0), cartesian=True, label="push")
        yield self.both(keypose(left + push + up, ql, 0.0), keypose(right + push + up, qr, 0.0), cartesian=True,
                        label="lift")

    def _success(self):
        return self.in_zone()

    def _instruction(self):
        return "push the box to the green area with both arms"


class _Handover(BimanualTask):
    """Pick a bar with the left gripper, hand it to the right gripper, which keeps it lifted."""

    bar = (0.035, 0.22, 0.035)   # lies along y
    grip_offset = 0.065          # m from the bar centre to each gripper along the bar
    handover = np.array([0.5, 0.0, 0.25])
    height = 0.05                # RLBench2: z >= 0.8 (0.05 m above the table)
    max_keyposes = 10
    colors = ("red",)

    def _create(self):
        self.items = [self.add_box(self.bar, HIDDEN, mass=0.08, friction=0.9, name=f"item_{k}")
                      for k in range(len(self.colors))]

    def _place(self, rng):
        n = len(self.items)
        self.item_colors = [self.colors[i] for i in rng.permutation(n)]
        xs = np.linspace(0.3, 0.66, n) if n > 1 else [rng.uniform(0.4, 0.55)]
        for k, b in enumerate(self.items):
            p = np.array([xs[k] + rng.uniform(-0.01, 0.01), rng.uniform(0.2, 0.28), self.bar[2] / 2])
            self.set_pose(b, p, _yaw_quat(rng.uniform(-0.25, 0.25)))
            self.set_color(b, COLORS[self.item_colors[k]])

    @property
    def target(self) -> int:
        return self.items[self.item_colors.index(self.colors[self.variation])]

    def _slots(self):
        order = [self.target] + [b for b in self.items if b != self.target]
        return [Body(b, "item", self.bar) for b in order]

    def _expert(self):
        p, q = self.pose(self.target)
        axis = quat_to_matrix(q)[:, 1]
        if axis[1] < 0:
            axis = -axis
        yaw_item = np.arctan2(axis[1], axis[0])          # bar direction towards +y
        opening = 0.75 if len(self.items) > 1 else 1.0   # narrower opening among neighbours
        grasp = p + self.grip_offset * axis + [0, 0, -0.004]
        q_pick = self.q_near("left", down(yaw_item))      # fingers close across the bar
        rest_r = keypose([0.45, -0.3, 0.35], self.q_near("right", down(np.pi / 2)), 1.0)
        yield self.both(keypose(grasp + [0, 0, 0.1], q_pick, opening), rest_r, label="above item")
        yield self.both(keypose(grasp, q_pick, 0.0), None, cartesian=True, label="grasp")
        yield self.both(keypose(grasp + [0, 0, 0.12], q_pick, 0.0), None, cartesian=True, label="lift")
        # Carry to the handover point with the bar along y: turn the grasp by the bar's yaw error
        # (the bar centre stays on the same side of the left gripper, towards -y).
        ql = quat_multiply(quat_from_axis_angle([0, 0, 1], np.pi / 2 - yaw_item), q_pick)
        qr = self.q_near("right", down(np.pi / 2))
        hl = self.handover + [0, self.grip_offset, 0]
        hr = self.handover + [0, -self.grip_offset, 0]
        yield self.both(keypose(hl, ql, 0.0), keypose(hr + [0, -0.05, 0.1], qr, 1.0), label="handover pose")
        yield self.both(None, keypose(hr + [0, 0, 0.002], qr, 0.0), cartesian=True, label="right grasps")
        yield self.both(keypose(hl, ql, 1.0), None, label="left releases")
        yield self.both(keypose(hl + [0, 0.12, 0.1], ql, 1.0), None, cartesian=True, label="left retreats")

    def _success(self):
        item = self.target
        lifted = self.position(item)[2] >= self.height + self.bar[2] / 2
        return bool(lifted and self.held("right") == item and item not in self.touching("left"))

    def _instruction(self):
        return f"hand over the {self.colors[self.variation]} item to the right arm"


@register
class HandoverItemEasy(_Handover):
    name = "handover_item_easy"
    variations = ("red",)
    colors = ("red",)


@register
class HandoverItem(_Handover):
    name = "handover_item"
    colors = tuple(COLORS)
    variations = tuple(COLORS)


@register
class CoordinatedLiftTray(BimanualTask):
    """Lift a tray with an item on it, level, with both grippers on its short rims (RLBench2: tray
    and item z >= 1.2, i.e. 0.45 m above the table)."""

    name = "coordinated_lift_tray"
    variations = ("tray",)
    height = 0.45
    item_size = 0.04
    max_keyposes = 6

    def _create(self):
        self.tray = self.add_asset("tray.urdf", HIDDEN, name="tray")
        self.item = self.add_box((self.item_size,) * 3, HIDDEN, mass=0.05, friction=0.9, rgba=COLORS["red"],
                                 name="item")

    def _place(self, rng):
        c = np.array([rng.uniform(0.45, 0.52), rng.uniform(-0.03, 0.03), 0.0])
        yaw = rng.uniform(-0.12, 0.12)
        self.set_pose(self.tray, c, _yaw_quat(yaw))
        R = quat_to_matrix(_yaw_quat(yaw))
        local = np.array([rng.uniform(-0.04, 0.04), rng.uniform(-0.08, 0.08), TRAY["plate"] + self.item_size / 2])
        self.set_pose(self.item, c + R @ local, _yaw_quat(rng.uniform(-np.pi, np.pi)))

    def _slots(self):
        return [Body(self.tray, "tray", (TRAY["depth"], TRAY["width"], TRAY["rim_height"])),
                Body(self.item, "item", (self.item_size,) * 3)]

    def _expert(self):
        p, q = self.pose(self.tray)
        R = quat_to_matrix(q)
        yaw = yaw_of(q)
        rim = TRAY["width"] / 2 - TRAY["rim"] / 2
        z = np.array([0, 0, TRAY["rim_height"] - 0.016])
        gl, gr = p + R @ [0, rim, 0] + z, p + R @ [0, -rim, 0] + z
        ql, qr = self.q_near("left", down(yaw)), self.q_near("right", down(yaw))
        up = np.array([0, 0, 0.1])
        yield self.both(keypose(gl + up, ql, 1.0), keypose(gr + up, qr, 1.0), label="above rims")
        yield self.both(keypose(gl, ql, 0.0), keypose(gr, qr, 0.0), cartesian=True, label="grasp rims")
        lift = np.array([0, 0, self.height + 0.05])
        yield self.both(keypose(gl + lift, ql, 0.0), keypose(gr + lift, qr, 0.0), cartesian=True, label="lift")

    def level(self) -> bool:
        return bool(quat_to_matrix(self.pose(self.tray)[1])[2, 2] > np.cos(np.radians(10)))

    def _success(self):
        held = self.tray in self.touching("left") and self.tray in self.touching("right")
        return bool(self.position(self.tray)[2] >= self.height and self.position(self.item)[2] >= self.height
                    and self.level() and held)

    def _instruction(self):
        return "lift the tray with both arms, keeping it level"


class _PedestalPick(BimanualTask):
    """Pinch a flat object on a pedestal at its +-y edges (horizontal approach, fingers vertical) and lift."""

    pedestal = (0.1, 0.1, 0.12)
    height = 0.25   # RLBench2: z >= 1.0 (0.25 m above the table)
    max_keyposes = 5
    executor = {"blocked_force": 50.0}

    def _create_pedestal(self):
        self.stand = self.add_box(self.pedestal, HIDDEN, mass=0.0, friction=0.6, rgba=(0.4, 0.4, 0.42, 1.0),
                                  name="pedestal")

    def pinch_steps(self, center, half_width, yaw):
        """Keyposes: beside both edges, in (pinch 2.5 cm of the edge), lift."""
        R = quat_to_matrix(_yaw_quat(yaw))
        yl, yr = R @ [0, 1.0, 0], R @ [0, -1.0, 0]
        ql = self.q_near("left", horizontal(yaw - np.pi / 2, roll=np.pi / 2))
        qr = self.q_near("right", horizontal(yaw + np.pi / 2, roll=np.pi / 2))
        inner = half_width - 0.025
        yield self.both(keypose(center + yl * (half_width + 0.08), ql, 1.0),
                        keypose(center + yr * (half_width + 0.08), qr, 1.0), label="beside edges")
        yield self.both(keypose(center + yl * inner, ql, 0.0), keypose(center + yr * inner, qr, 0.0), cartesian=True,
                        label="pinch edges")
        up = np.array([0, 0, self.height + 0.06 - center[2]])
        yield self.both(keypose(center + yl * inner + up, ql, 0.0), keypose(center + yr * inner + up, qr, 0.0),
                        cartesian=True, label="lift")


@register
class BimanualPickPlate(_PedestalPick):
    """Lift a plate resting on a stand by pinching its rim on both sides (RLBench2: plate z >= 1.0)."""

    name = "bimanual_pick_plate"
    variations = ("plate",)
    radius, thickness = 0.11, 0.015

    def _create(self):
        self._create_pedestal()
        self.plate = self.add_cylinder(self.radius, self.thickness, HIDDEN, mass=0.2, friction=0.9,
                                       rgba=(0.95, 0.95, 0.92, 1.0), name="plate")

    def _place(self, rng):
        c = np.array([rng.uniform(0.47, 0.53), rng.uniform(-0.03, 0.03)])
        self.set_pose(self.stand, np.append(c, self.pedestal[2] / 2))
        off = rng.uniform(-0.01, 0.01, 2)
        self.set_pose(self.plate, np.append(c + off, self.pedestal[2] + self.thickness / 2))

    def _slots(self):
        return [Body(self.plate, "plate", (2 * self.radius, 2 * self.radius, self.thickness))]

    def _expert(self):
        yield from self.pinch_steps(self.position(self.plate), self.radius, 0.0)

    def _success(self):
        return bool(self.position(self.plate)[2] >= self.height)

    def _instruction(self):
        return "pick up the plate with both arms"


@register
class BimanualPickLaptop(_PedestalPick):
    """Lift a closed laptop from a stand with both grippers (RLBench2: lid z >= 1.0)."""

    name = "bimanual_pick_laptop"
    variations = ("laptop",)

    def _create(self):
        self._create_pedestal()
        self.laptop = self.add_asset("laptop.urdf", HIDDEN, name="laptop")
        self.lid = self.link(self.laptop, "lid")

    def _place(self, rng):
        c = np.array([rng.uniform(0.47, 0.53), rng.uniform(-0.03, 0.03)])
        self.set_pose(self.stand, np.append(c, self.pedestal[2] / 2))
        self.yaw = rng.uniform(-0.15, 0.15)
        self.set_pose(self.laptop, np.append(c + rng.uniform(-0.01, 0.01, 2), self.pedestal[2]), _yaw_quat(self.yaw))
        self.set_joint(self.laptop, "hinge", 0.0)

    def _slots(self):
        return [Body(self.laptop, "laptop", (LAPTOP["depth"], LAPTOP["width"], 2 * LAPTOP["half"])),
                Body(self.laptop, "laptop_lid", (LAPTOP["depth"], LAPTOP["width"], LAPTOP["half"]), self.lid)]

    def _expert(self):
        p, q = self.pose(self.laptop)
        center = p + [0, 0, LAPTOP["half"]]
        yield from self.pinch_steps(center, LAPTOP["width"] / 2, yaw_of(q))

    def _success(self):
        return bool(self.position(self.laptop, self.lid)[2] >= self.height)

    def _instruction(self):
        return "pick up the laptop with both arms"


class BimanualStraightenRope(BimanualTask):
    """Grasp both ends of a bent rope and lay it straight with each end in its zone."""

    name = "bimanual_straighten_rope"
    variations = ("rope",)
    zone = 0.1
    max_keyposes = 8

    def _create(self):
        self.rope = self.add_asset("rope.urdf", HIDDEN, name="rope")
        n = ROPE["segments"]
        self.head, self.tail = self.link(self.rope, "seg_0"), self.link(self.rope, f"seg_{n - 1}")
        self.zones = [self.add_asset("zone.urdf", HIDDEN, fixed_base=True, name=f"zone_{k}") for k in range(2)]

    def _place(self, rng):
        n = ROPE["segments"]
        x0 = rng.uniform(0.42, 0.5)
        # Head on the left (+y), the rope heading towards -y with random bends in the plane.
        self.set_pose(self.rope, [x0, rng.uniform(0.12, 0.17), ROPE["radius"] + 0.001],
                      _yaw_quat(-np.pi / 2 + rng.uniform(-0.3, 0.3)))
        q = np.zeros(self.scene.num_joints(self.rope))
        bends = rng.uniform(-0.5, 0.5, n - 1)
        for k in range(n - 1):
            q[self.scene.joint_index(self.rope, f"yaw_{k}")] = bends[k]
        self.scene.set_joint_positions(self.rope, q)
        span = 0.34
        self.goals = [np.array([0.5, span / 2, 0.0]) + [rng.uniform(-0.03, 0.03), 0, 0],
                      np.array([0.5, -span / 2, 0.0]) + [rng.uniform(-0.03, 0.03), 0, 0]]
        for z, g in zip(self.zones, self.goals):
            self.set_pose(z, g)

    def end_point(self, which: str) -> np.ndarray:
        """World position of the rope's head (outer end of seg_0) or tail (outer end of the last segment)."""
        if which == "head":
            return self.position(self.rope, self.head)
        p, q = self.pose(self.rope, self.tail)
        return p + quat_to_matrix(q) @ [ROPE["segment_length"], 0, 0]

    def _slots(self):
        seg = (ROPE["segment_length"], 2 * ROPE["radius"], 2 * ROPE["radius"])
        return [Body(self.rope, "rope_end", seg, self.head), Body(self.rope, "rope_end", seg, self.tail),
                Body(self.zones[0], "target_zone", (self.zone, self.zone, 0.002)),
                Body(self.zones[1], "target_zone", (self.zone, self.zone, 0.002))]

    def _expert(self):
        grips = []
        for link in (self.head, self.tail):
            p, q = self.pose(self.rope, link)
            axis = quat_to_matrix(q)[:, 0]
            grips.append((p + axis * ROPE["segment_length"] / 2, np.arctan2(axis[1], axis[0])))
        (gl, yl), (gr, yr) = grips
        ql, qr = self.q_near("left", down(yl)), self.q_near("right", down(yr))
        z = np.array([0, 0, ROPE["radius"] - 0.003])
        gl, gr = gl * [1, 1, 0] + z, gr * [1, 1, 0] + z
        up = np.array([0, 0, 0.08])
        yield self.both(keypose(gl + up, ql, 1.0), keypose(gr + up, qr, 1.0), label="above ends")
        yield self.both(keypose(gl, ql, 0.0), keypose(gr, qr, 0.0), cartesian=True, label="grasp ends")
        yield self.both(keypose(gl + [0, 0, 0.04], ql, 0.0), keypose(gr + [0, 0, 0.04], qr, 0.0), cartesian=True,
                        label="lift ends")
        # Each grasp sits half a segment inside its end: place the grasps so the ends land on the goals.
        inset = ROPE["segment_length"] / 2
        tl = self.goals[0] + [0, -inset, 0] + z
        tr = self.goals[1] + [0, inset, 0] + z
        ql2, qr2 = self.q_near("left", down(-np.pi / 2)), self.q_near("right", down(np.pi / 2))
        yield self.both(keypose(tl + [0, 0, 0.04], ql2, 0.0), keypose(tr + [0, 0, 0.04], qr2, 0.0), cartesian=True,
                        label="pull apart")
        yield self.both(keypose(tl, ql2, 1.0), keypose(tr, qr2, 1.0), cartesian=True, label="lay down")
        yield self.both(keypose(tl + up, ql2, 1.0), keypose(tr + up, qr2, 1.0), cartesian=True, label="retreat")

    def _success(self):
        ok = []
        for which, g in zip(("head", "tail"), self.goals):
            d = self.end_point(which)[:2] - g[:2]
            ok.append(bool(np.all(np.abs(d) < self.zone / 2)))
        return all(ok)

    def _instruction(self):
        return "straighten the rope with both ends in their zones"


@register
class CoordinatedPutItemInDrawer(BimanualTask):
    """The left arm pulls the named drawer open while the right arm picks up the item; the right arm
    then puts it into the drawer (RLBench2 coordinated_put_item_in_drawer)."""

    name = "coordinated_put_item_in_drawer"
    variations = ("bottom", "middle", "top")
    size = 0.04
    max_keyposes = 10

    def _create(self):
        self.cabinet = self.add_asset("cabinet.urdf", HIDDEN, fixed_base=True, name="cabinet")
        self.drawers = [self.link(self.cabinet, f"drawer_{k}") for k in range(CABINET["drawers"])]
        self.item = self.add_box((self.size,) * 3, HIDDEN, mass=0.08, friction=0.9, rgba=COLORS["yellow"], name="item")

    def _place(self, rng):
        self.yaw = rng.uniform(-0.15, 0.15)
        R = quat_to_matrix(_yaw_quat(self.yaw))
        front = np.array([rng.uniform(0.55, 0.6), rng.uniform(0.02, 0.08), 0.0])
        self.set_pose(self.cabinet, front + R @ [CABINET["depth"] / 2, 0, 0], _yaw_quat(self.yaw))
        for k in range(CABINET["drawers"]):
            self.set_joint(self.cabinet, f"slide_{k}", 0.0)
        self.set_pose(self.item, [rng.uniform(0.38, 0.48), rng.uniform(-0.32, -0.24), self.size / 2],
                      _yaw_quat(rng.uniform(-np.pi, np.pi)))

    opening = OpenDrawer.opening
    handle_position = OpenDrawer.handle_position

    def _slots(self):
        k = self.variation
        return [Body(self.item, "item", (self.size,) * 3),
                Body(self.cabinet, "drawer_handle", (0.016, 0.016, CABINET["handle_length"]), self.drawers[k]),
                Body(self.cabinet, "drawer", (CABINET["depth"], CABINET["width"], CABINET["drawer_height"]),
                     self.drawers[k])]

    def _expert(self):
        k = self.variation
        handle = self.handle_position(k)
        out = quat_to_matrix(_yaw_quat(self.yaw)) @ np.array([-1.0, 0.0, 0.0])
        pull = 0.85 * CABINET["travel"]
        qh = self.orient("left", [handle + 0.1 * out, handle, handle + pull * out], self.side_grasps(self.yaw))
        p, q = self.pose(self.item)
        grasp = p + [0, 0, -0.002]
        qi = self.orient("right", [grasp + [0, 0, 0.1], grasp], [down(_grasp_yaw(yaw_of(q)))])
        yield self.both(keypose(handle + 0.1 * out, qh, 1.0), keypose(grasp + [0, 0, 0.1], qi, 1.0),
                        label="pre-grasp handle / above item")
        yield self.both(keypose(handle, qh, 0.0), keypose(grasp, qi, 0.0), cartesian=True,
                        label="grasp handle / grasp item")
        yield self.both(keypose(handle + pull * out, qh, 0.0), keypose(grasp + [0, 0, 0.3], qi, 0.0),
                        cartesian=True, label="pull drawer / lift item")
        yield self.both(keypose(handle + pull * out, qh, 1.0), None, label="release handle")
        yield self.both(keypose(handle + (pull + 0.08) * out, qh, 1.0), None, cartesian=True, label="left retreats")
        target = _drawer_interior(self, k)
        above = target + [0, 0, max(0.1, 0.43 - target[2])]
        qp = self.orient("right", [above, target], [down(self.yaw)])
        yield self.both(None, keypose(above, qp, 0.0), label="carry above drawer")
        yield self.both(None, keypose(target, qp, 0.0), cartesian=True, label="lower")
        yield self.both(None, keypose(target, qp, 1.0), label="release")
        yield self.both(None, keypose(target + [0, 0, 0.12], qp, 1.0), cartesian=True, label="retreat")

    def _success(self):
        return _inside_drawer(self, self.item, self.variation, self.size) and \
            self.item not in self.touching("right") and self.item not in self.touching("left")

    def _instruction(self):
        return f"put the item in the {self.variations[self.variation]} drawer"


def _arc_keyposes(hinge, axis_sign, local_xy, angles, heading0, z, gripper):
    """TCP keyposes holding a handle on a door that turns about a vertical hinge: the handle at
    ``hinge + Rz(axis_sign * a) local_xy`` and the approach heading ``heading0 + axis_sign * a``."""
    out = []
    for a in angles:
        c, s = np.cos(axis_sign * a), np.sin(axis_sign * a)
        xy = np.array([c * local_xy[0] - s * local_xy[1], s * local_xy[0] + c * local_xy[1]])
        out.append((np.array([hinge[0] + xy[0], hinge[1] + xy[1], z]), heading0 + axis_sign * a, gripper))
    return out


class CoordinatedPutBottleInFridge(BimanualTask):
    """The left arm swings the fridge door open by its handle; the right arm picks up the bottle with
    a side grasp and puts it inside; both grippers end empty (RLBench2 coordinated_put_bottle_in_fridge)."""

    name = "coordinated_put_bottle_in_fridge"
    variations = ("bottle",)
    open_angle = np.radians(100)
    max_keyposes = 16

    def _create(self):
        self.fridge = self.add_asset("fridge.urdf", HIDDEN, fixed_base=True, name="fridge")
        self.door = self.link(self.fridge, "door")
        self.bottle = self.add_asset("bottle.urdf", HIDDEN, name="bottle")

    def _place(self, rng):
        self.front = rng.uniform(0.56, 0.6)
        self.center_y = rng.uniform(0.02, 0.07)
        self.set_pose(self.fridge, [self.front + FRIDGE["depth"] / 2, self.center_y, 0.0])
        self.set_joint(self.fridge, "hinge", 0.0)
        self.set_pose(self.bottle, [rng.uniform(0.36, 0.44), rng.uniform(-0.3, -0.22), 0.0])

    @property
    def hinge(self) -> np.ndarray:
        return np.array([self.front, self.center_y + FRIDGE["width"] / 2])

    def handle_local(self) -> np.ndarray:
        """Handle bar centre relative to the hinge, door closed (x, y)."""
        d = FRIDGE
        return np.array([-d["door_thickness"] - d["handle_standoff"] + d["handle_thickness"] / 2,
                         -d["width"] + d["handle_offset"]])

    def inside(self) -> bool:
        d = FRIDGE
        p = self.position(self.bottle)
        return bool(self.front + 0.01 < p[0] < self.front + d["depth"] - d["wall"]
                    and abs(p[1] - self.center_y) < d["width"] / 2 - d["wall"] and p[2] < 0.2)

    def _slots(self):
        d = FRIDGE
        return [Body(self.bottle, "bottle", (2 * BOTTLE["radius"],) * 2 + (BOTTLE["height"] + BOTTLE["neck_height"],)),
                Body(self.fridge, "door_handle", (0.016, 0.016, d["handle_length"]), self.door),
                Body(self.fridge, "fridge", (d["depth"], d["width"], d["height"]))]

    def _expert(self):
        z_handle = FRIDGE["height"] / 2
        angles = np.linspace(0.0, self.open_angle, 6)
        arc = _arc_keyposes(self.hinge, -1.0, self.handle_local(), angles, 0.0, z_handle, 0.0)
        pre_p = arc[0][0] + [-0.1, 0, 0]
        qh = lambda heading: self.q_near("left", horizontal(heading))  # noqa: E731
        b = self.position(self.bottle)
        grasp_z = 0.07
        qb = self.q_near("right", horizontal(0.0))
        bottle_grasp = np.array([b[0], b[1], grasp_z])
        yield self.both(keypose(pre_p, qh(0.0), 1.0), keypose(bottle_grasp + [-0.1, 0, 0], qb, 1.0),
                        label="pre-grasp handle / bottle")
        yield self.both(keypose(arc[0][0], qh(0.0), 0.0), keypose(bottle_grasp, qb, 0.0), cartesian=True,
                        label="grasp handle / bottle")
        yield self.both(None, keypose(bottle_grasp + [0, 0, 0.03], qb, 0.0), cartesian=True, label="lift bottle")
        for p, heading, g in arc[1:]:
            yield self.both(keypose(p, qh(heading), 0.0), None, cartesian=True, label="swing door")
        inside = np.array([self.front + 0.12, self.center_y - 0.02, FRIDGE["wall"] + grasp_z + 0.004])
        yield self.both(None, keypose(inside + [-0.22, 0, 0.01], qb, 0.0), label="bottle before fridge")
        yield self.both(None, keypose(inside + [0, 0, 0.01], qb, 0.0), cartesian=True, label="insert bottle")
        yield self.both(None, keypose(inside, qb, 1.0), cartesian=True, label="put down, release")
        yield self.both(None, keypose(inside + [-0.25, 0, 0], qb, 1.0), cartesian=True, label="right retreats")
        p_last, heading_last, _ = arc[-1]
        yield self.both(keypose(p_last, qh(heading_last), 1.0), None, label="release door")
        back = np.array([np.cos(heading_last), np.sin(heading_last), 0.0])
        yield self.both(keypose(p_last - 0.1 * back, qh(heading_last), 1.0), None, cartesian=True,
                        label="left retreats")

    def _success(self):
        empty = all(self.bottle not in self.touching(a) and self.fridge not in self.touching(a) for a in ARMS)
        return self.inside() and empty

    def _instruction(self):
        return "open the fridge and put the bottle inside"


@register
class CoordinatedTakeTrayOutOfOven(BimanualTask):
    """The oven door is open; both arms grasp the tray's two handles, slide it out of the oven, and
    let go (RLBench2 coordinated_take_tray_out_of_oven: tray outside the oven, both grippers empty)."""

    name = "coordinated_take_tray_out_of_oven"
    variations = ("tray",)
    max_keyposes = 8

    def _create(self):
        self.oven = self.add_asset("oven.urdf", HIDDEN, fixed_base=True, name="oven")
        self.door = self.link(self.oven, "door")
        self.tray = self.add_asset("oven_tray.urdf", HIDDEN, name="oven_tray")

    def _place(self, rng):
        self.front = rng.uniform(0.58, 0.62)
        y = rng.uniform(-0.03, 0.03)
        self.set_pose(self.oven, [self.front + OVEN["depth"] / 2, y, 0.0])
        self.set_joint(self.oven, "hinge", 1.57)
        z = OVEN["base"] + OVEN["rail_height"] + 0.004
        self.set_pose(self.tray, [self.front + 0.02 + OVEN_TRAY["depth"] / 2 + rng.uniform(0.0, 0.01),
                                  y + rng.uniform(-0.01, 0.01), z])

    def out_of_oven(self) -> bool:
        return bool(self.position(self.tray)[0] + OVEN_TRAY["depth"] / 2 < self.front + 0.02)

    def _slots(self):
        d = OVEN_TRAY
        return [Body(self.tray, "tray", (d["depth"], d["width"], 0.02)),
                Body(self.oven, "oven", (OVEN["depth"], OVEN["width"], OVEN["height"] + OVEN["base"]))]

    def _expert(self):
        d = OVEN_TRAY
        p, q = self.pose(self.tray)
        R = quat_to_matrix(q)
        hx = -d["depth"] / 2 - d["handle_standoff"] + d["handle_thickness"] / 2
        gl = p + R @ [hx, d["handle_y"], d["handle_length"] / 2]
        gr = p + R @ [hx, -d["handle_y"], d["handle_length"] / 2]
        back = np.array([-0.1, 0, 0])
        pull = np.array([-(d["depth"] + 0.04), 0, 0.01])
        grasps = self.side_grasps(0.0, pitches=(0.0, 0.3, 0.6, 0.8))
        ql = self.orient("left", [gl + back, gl, gl + pull], grasps)
        qr = self.orient("right", [gr + back, gr, gr + pull], grasps)
        yield self.both(keypose(gl + back, ql, 1.0), keypose(gr + back, qr, 1.0), label="before handles")
        yield self.both(keypose(gl, ql, 0.0), keypose(gr, qr, 0.0), cartesian=True, label="grasp handles")
        yield self.both(keypose(gl + pull, ql, 0.0), keypose(gr + pull, qr, 0.0), cartesian=True, label="pull out")
        yield self.both(keypose(gl + pull, ql, 1.0), keypose(gr + pull, qr, 1.0), label="release")
        up = np.array([-0.03, 0, 0.12])
        yield self.both(keypose(gl + pull + up, ql, 1.0), keypose(gr + pull + up, qr, 1.0), label="retreat")

    def _success(self):
        empty = all(self.tray not in self.touching(a) for a in ARMS)
        return self.out_of_oven() and empty

    def _instruction(self):
        return "take the tray out of the oven with both arms"
