"""Live web viewer (viser): the Bullet scene, the current decision and its energies in a browser.

``energyaction view --task dual_push_buttons [--models runs/demo/stage2/seed0_n20]`` or, from
Python / a notebook::

    from energyaction.viewer import Viewer
    v = Viewer("dual_push_buttons", models=None, port=0)   # port 0: a free port; v.url
    v.step(); v.resample(method="independent", w_left=0.5)
    v.show()            # inline in Jupyter (viser's embedded client)
    v.close()

The page (viser's client, served from the viser wheel; nothing else from the file system):

- the scene: both Pandas (their URDF meshes), the table and the task's objects, moved at the
  executor's intermediate physics frames while a keypose runs (``frame_every`` physics steps,
  paced to ``speed`` x real time); buttons Play/Pause, Step, Reset and an episode seed picker;
- the current decision: candidate keyposes of the chosen method as gripper sketches with axes for
  both arms (left blue, right orange; the executed one drawn thicker), each sampler step's
  ``x1_hat`` as a polyline per arm (light to dark), the executed keypose path (green);
- controls that re-sample the current decision live: method, w_L, w_R, gamma, steps, sampler
  (Euler, midpoint (second order), DDIM, DDPM, Algorithm 1), arm kinds per arm, candidates;
- the energy panel: E_total / E_comp / E_coord, the six weighted terms, and the landscape over two
  chosen coordinates with the x1_hat trajectory (start point marked).

It binds 127.0.0.1 unless ``host`` says otherwise; viser has no authentication, so exposing it
(``--host 0.0.0.0``) lets anyone who can reach the port drive the viewer (a warning says so).
"""
from __future__ import annotations

import threading
import time
import warnings
from dataclasses import replace
from typing import Dict, List, Optional, Tuple

import numpy as np

from .session import KINDS, METHODS, SAMPLERS, DecisionSettings, DecisionView, EpisodeSession

__all__ = ["Viewer", "LOOPBACK", "ARM_COLORS"]

LOOPBACK = "127.0.0.1"
ARM_COLORS = {"left": (40, 110, 220), "right": (235, 130, 30)}
_PATH_COLOR = (30, 170, 60)


def _wxyz(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) -> unit quaternion (w, x, y, z) (Shepperd's method)."""
    m = np.asarray(R, np.float64)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def _rotation(q_xyzw: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) -> rotation matrix (3, 3)."""
    x, y, z, w = np.asarray(q_xyzw, np.float64) / max(np.linalg.norm(q_xyzw), 1e-12)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, np.float64)
    q = q / max(np.linalg.norm(q), 1e-12)
    return np.array([q[3], q[0], q[1], q[2]])


def _shape_mesh(inst: dict) -> Tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), faces (F, 3)) of a visual instance in its shape frame."""
    import trimesh
    kind, size = inst["type"], np.asarray(inst["size"], np.float64)
    if kind == "mesh":
        return np.asarray(inst["vertices"], np.float32), np.asarray(inst["triangles"], np.int32)
    if kind == "box":
        m = trimesh.creation.box(extents=size)
    elif kind == "sphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif kind == "cylinder":
        m = trimesh.creation.cylinder(radius=size[0], height=size[1], sections=24)
    elif kind == "capsule":
        m = trimesh.creation.capsule(radius=size[0], height=size[1], count=[16, 16])
    else:
        raise ValueError(f"visual instance: unknown shape type {kind!r}")
    return np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.int32)


def _gripper_segments(keypose: np.ndarray, opening: float = 0.04) -> np.ndarray:
    """(4, 2, 3) world segments sketching a parallel gripper at a TCP keypose [p, q xyzw, g]."""
    p, R = keypose[:3], _rotation(keypose[3:7])
    w = opening * (0.5 + 0.5 * float(keypose[7] >= 0.5))
    local = np.array([[[0, -w, -0.045], [0, w, -0.045]], [[0, -w, -0.045], [0, -w, 0.0]],
                      [[0, w, -0.045], [0, w, 0.0]], [[0, 0, -0.045], [0, 0, -0.09]]], np.float64)
    return local @ R.T + p


def exposure_warning(host: str, port: int) -> None:
    """RuntimeWarning when ``host`` is not a loopback address (viser has no authentication)."""
    if host not in (LOOPBACK, "localhost", "::1"):
        warnings.warn(f"energyaction viewer: listening on {host}:{port} without authentication; anyone who "
                      f"can reach this port can watch and drive the viewer", RuntimeWarning, stacklevel=3)


class Viewer:
    """The live viewer over an :class:`EpisodeSession` (see the module docstring).

    Args:
        task: Bullet task name. models: stage-2 folder or None (untrained arms, expert drives).
        seed: first episode seed. host: interface to bind (default 127.0.0.1). port: TCP port (0 = free).
        settings: initial :class:`DecisionSettings`. frame_every: physics steps per scene update.
        speed: playback speed (1 = real time of the simulation; 0 = as fast as possible).
        landscape: compute the energy landscape for every decision.
    """

    def __init__(self, task: str = "dual_push_buttons", models=None, *, seed: int = 0, host: str = LOOPBACK,
                 port: int = 8080, settings: Optional[DecisionSettings] = None, frame_every: int = 8,
                 speed: float = 1.0, landscape: bool = True, source: Optional[str] = None):
        import viser
        if not isinstance(host, str) or not host:
            raise ValueError(f"host: expected an interface address, got {host!r}")
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(f"port: expected an integer in [0, 65535], got {port!r}")
        exposure_warning(host, port)
        if port == 0:
            import socket
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
                s.bind((LOOPBACK if host in ("localhost", LOOPBACK) else host, 0))
                port = s.getsockname()[1]
        self.settings = (settings or DecisionSettings()).validated()
        self.session = EpisodeSession(task, models, seed=seed, source=source)
        if not self.session.trained and self.settings.method == "joint":
            self.settings = replace(self.settings, method="full")
        self.frame_every = int(frame_every)
        self.speed = float(speed)
        self.with_landscape = bool(landscape)
        self._lock = threading.RLock()
        self._playing = threading.Event()
        self._closing = threading.Event()
        self._last_frame_wall = None
        self.server = viser.ViserServer(host=host, port=port, label="energyaction", verbose=False)
        self.host, self.port = host, int(self.server.get_port())
        self.server.scene.set_up_direction("+z")
        self.server.initial_camera.position = (1.75, -0.05, 1.05)
        self.server.initial_camera.look_at = (0.35, 0.0, 0.1)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        self._meshes: Dict[int, object] = {}
        self._links: List[Tuple[int, int, np.ndarray]] = []
        self._scene_key = None
        self.view: Optional[DecisionView] = None
        self.error: Optional[str] = None
        self._build_gui()
        self.sync_scene()
        self.session.on_frame.append(self._on_frame)
        self.resample()
        self._worker = threading.Thread(target=self._play_loop, name="energyaction-viewer", daemon=True)
        self._worker.start()

    # ------------------------------------------------------------------ public API
    @property
    def url(self) -> str:
        h = self.host if self.host not in ("0.0.0.0", "::") else LOOPBACK
        return f"http://{h}:{self.port}/"

    def step(self) -> Dict[str, object]:
        """Execute the next keypose (the decision's action, or the expert's), then re-sample."""
        with self._lock:
            if self.session.done:
                return {"success": self.session.success, "action": None}
            if self.session.source == "policy" and self.view is not None:
                info = self.session.step(self.view.action, frame_every=self.frame_every)
            else:
                info = self.session.step(frame_every=self.frame_every)
            self.sync_scene()
            self._draw_executed()
            if not self.session.done:
                self.resample()
            self._update_status()
            return info

    def reset(self, seed: Optional[int] = None) -> None:
        with self._lock:
            self.session.reset(seed)
            self.sync_scene()
            self._draw_executed()
            self.resample()
            self._update_status()

    def resample(self, **changes) -> DecisionView:
        """Re-sample the current decision with the settings changed by ``changes``
        (:class:`DecisionSettings` fields) and redraw it."""
        with self._lock:
            if changes:
                self.settings = replace(self.settings, **changes).validated()
                self._sync_controls()
            try:
                self.view = self.session.decide(self.settings, landscape=self.with_landscape)
                self.error = None
            except ValueError as e:   # e.g. a kind the models folder lacks: shown, not fatal
                self.error = str(e)
                self._status_md.content = f"**error:** {e}"
                return self.view
            self._draw_decision()
            return self.view

    def play(self) -> None:
        self._playing.set()
        self._play.value = True

    def pause(self) -> None:
        self._playing.clear()
        self._play.value = False

    def show(self, height: int = 500) -> None:
        """Inline viewer in a Jupyter notebook (an IFrame of this server's page)."""
        from IPython.display import IFrame, display
        display(IFrame(self.url, width="100%", height=int(height)))

    def close(self) -> None:
        self._closing.set()
        self._playing.clear()
        self._worker.join(timeout=10)
        self.server.stop()

    def __enter__(self) -> "Viewer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ scene
    def sync_scene(self) -> None:
        """(Re)create meshes when the scene's bodies change, then move them to the current poses."""
        scene = self.session.world.scene
        insts = scene.visual_instances()
        key = tuple((int(i["segmentation_id"]), i["type"], tuple(np.round(np.asarray(i["size"]), 5))) for i in insts)
        if key != self._scene_key:
            from ..sim import decode_segmentation_id
            for h in self._meshes.values():
                h.remove()
            self._meshes, self._links = {}, []
            for k, inst in enumerate(insts):
                verts, faces = _shape_mesh(inst)
                rgba = np.clip(np.asarray(inst["rgba"], np.float64), 0, 1)
                color = tuple(int(round(255 * c)) for c in rgba[:3])
                self._meshes[k] = self.server.scene.add_mesh_simple(
                    f"/scene/shape_{k}", verts, faces, color=color, opacity=None if rgba[3] >= 0.999 else float(rgba[3]),
                    flat_shading=False)
                body, link = decode_segmentation_id(int(inst["segmentation_id"]))
                T_link = np.asarray(scene.link_pose(body, link))
                self._links.append((body, link, np.linalg.inv(T_link) @ np.asarray(inst["world_from_shape"])))
            self._scene_key = key
        self._move_meshes()

    def _move_meshes(self) -> None:
        scene = self.session.world.scene
        cache: Dict[Tuple[int, int], np.ndarray] = {}
        with self.server.atomic():
            for k, (body, link, link_from_shape) in enumerate(self._links):
                if (body, link) not in cache:
                    cache[(body, link)] = np.asarray(scene.link_pose(body, link))
                T = cache[(body, link)] @ link_from_shape
                h = self._meshes[k]
                h.position = T[:3, 3]
                h.wxyz = _wxyz(T[:3, :3])

    def _on_frame(self, _t: float) -> None:
        self._move_meshes()
        if self.speed > 0:   # pace to the simulation clock
            period = self.frame_every * self.session.world.scene.time_step / self.speed
            now = time.perf_counter()
            if self._last_frame_wall is not None:
                wait = period - (now - self._last_frame_wall)
                if wait > 0:
                    time.sleep(min(wait, 0.5))
            self._last_frame_wall = time.perf_counter()

    # ------------------------------------------------------------------ drawing
    def _draw_decision(self) -> None:
        v = self.view
        sc = self.server.scene
        with self.server.atomic():
            for a, arm in enumerate(("left", "right")):
                sl = slice(8 * a, 8 * a + 8)
                segs = np.concatenate([_gripper_segments(c[sl]) for c in v.candidates[1:]]) if len(v.candidates) > 1 \
                    else np.zeros((0, 2, 3))
                col = ARM_COLORS[arm]
                if len(segs):
                    sc.add_line_segments(f"/decision/{arm}/candidates", segs.astype(np.float32),
                                         colors=np.array(col, np.uint8), thickness=0.003)
                sc.add_line_segments(f"/decision/{arm}/chosen", _gripper_segments(v.action[sl]).astype(np.float32),
                                     colors=np.array(col, np.uint8), thickness=0.007)
                kp = v.action[sl]
                sc.add_frame(f"/decision/{arm}/chosen_frame", axes_length=0.06, axes_radius=0.003,
                             position=kp[:3], wxyz=_xyzw_to_wxyz(kp[3:7]))
                pts = v.x1_hat[:, 8 * a:8 * a + 3]
                if len(pts) >= 2:
                    seg = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
                    shade = np.linspace(0.35, 1.0, len(seg))[:, None]
                    cols = (255 - shade * (255 - np.array(col)[None])).astype(np.uint8)
                    sc.add_line_segments(f"/decision/{arm}/x1_hat", seg, colors=np.repeat(cols[:, None], 2, axis=1),
                                         thickness=0.004)
                    sc.add_point_cloud(f"/decision/{arm}/x1_hat_points", pts.astype(np.float32),
                                       colors=np.repeat(cols[:1], len(pts), axis=0) if len(cols) else col,
                                       point_size=0.012, point_shape="circle")
        self._draw_executed()
        self._update_panels()

    def _draw_executed(self) -> None:
        path = np.asarray(self.session.executed)
        for a, arm in enumerate(("left", "right")):
            pts = path[:, 8 * a:8 * a + 3]
            name = f"/executed/{arm}"
            if len(pts) >= 2:
                seg = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
                self.server.scene.add_line_segments(name, seg, colors=np.array(_PATH_COLOR, np.uint8), thickness=0.006)
            self.server.scene.add_point_cloud(f"{name}_points", pts.astype(np.float32),
                                              colors=np.array(_PATH_COLOR, np.uint8), point_size=0.015,
                                              point_shape="circle")

    def _update_panels(self) -> None:
        from ..energy import TERM_NAMES
        v = self.view
        a = v.action
        self._action_md.content = (
            f"**sampled action** ({v.settings.method}, {v.sampler}, {v.steps} steps, {v.ms:.1f} ms)  \n"
            f"left  p = ({a[0]:+.3f}, {a[1]:+.3f}, {a[2]:+.3f}) g = {a[7]:.0f}  \n"
            f"right p = ({a[8]:+.3f}, {a[9]:+.3f}, {a[10]:+.3f}) g = {a[15]:.0f}")
        e = v.energies
        rows = "\n".join(f"| {n} | {t:.4g} | {w:.3f} | {wt:.4g} |" for n, t, w, wt in
                         zip(TERM_NAMES, v.terms, v.weights, v.weighted))
        self._energy_md.content = (f"E_total **{e['total']:.4g}** = E_comp {e['comp']:.4g} + E_coord {e['coord']:.4g}\n\n"
                                   f"| term | raw | weight | weighted |\n|---|---|---|---|\n{rows}")
        if v.landscape is not None:
            fig = self.session.landscape_figure(v, self._quantity.value, size=(4.6, 3.6))
            fig.canvas.draw()
            img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
            self._landscape.image = img
        self._update_status()

    def _update_status(self) -> None:
        s = self.session
        state = "success" if s.success else ("over" if s.done else "running")
        self._status_md.content = (f"**{s.task_name}** seed {s.seed}, keypose {s.t}/{s.env.max_keyposes}, {state}; "
                                   f"models: {'trained ' + str(s.models_dir) if s.trained else 'untrained arms'}; "
                                   f"executes: {s.source}")

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui = self.server.gui
        s = self.settings
        kinds = self.session.available_kinds()
        methods = [m for m in METHODS if m != "joint" or self.session.has_joint()]
        self._status_md = gui.add_markdown("")
        with gui.add_folder("Episode"):
            self._seed = gui.add_number("seed", initial_value=int(self.session.seed), min=0, step=1)
            self._reset_btn = gui.add_button("Reset")
            self._play = gui.add_checkbox("Play", initial_value=False)
            self._step_btn = gui.add_button("Step")
            self._source = gui.add_dropdown("executes", ("policy", "expert"), initial_value=self.session.source)
            self._speed = gui.add_slider("speed", min=0.0, max=4.0, step=0.25, initial_value=self.speed)
        with gui.add_folder("Decision"):
            self._action_md = gui.add_markdown("")
            self._method = gui.add_dropdown("method", tuple(methods), initial_value=s.method)
            self._w_left = gui.add_slider("w_L", min=0.0, max=3.0, step=0.05, initial_value=s.w_left)
            self._w_right = gui.add_slider("w_R", min=0.0, max=3.0, step=0.05, initial_value=s.w_right)
            self._gamma = gui.add_slider("gamma", min=0.0, max=1.0, step=0.01, initial_value=s.gamma)
            self._steps = gui.add_number("steps (0 = default)", initial_value=int(s.steps or 0), min=0, max=1000, step=1)
            self._sampler = gui.add_dropdown("sampler", ("default",) + SAMPLERS, initial_value=s.sampler or "default")
            self._left_kind = gui.add_dropdown("left kind", tuple(kinds["left"]) or KINDS, initial_value=s.left_kind
                                               if s.left_kind in kinds["left"] else (kinds["left"] or KINDS)[0])
            self._right_kind = gui.add_dropdown("right kind", tuple(kinds["right"]) or KINDS, initial_value=s.right_kind
                                                if s.right_kind in kinds["right"] else (kinds["right"] or KINDS)[0])
            self._candidates = gui.add_slider("candidates", min=1, max=32, step=1, initial_value=s.candidates)
            self._resample_btn = gui.add_button("Re-sample")
        with gui.add_folder("Energy"):
            from ..energy import ACTION_AXES
            self._energy_md = gui.add_markdown("")
            self._axis0 = gui.add_dropdown("landscape x", ACTION_AXES, initial_value=s.axes[0])
            self._axis1 = gui.add_dropdown("landscape y", ACTION_AXES, initial_value=s.axes[1])
            self._quantity = gui.add_dropdown("quantity", ("total", "comp", "coord"), initial_value="total")
            self._landscape = gui.add_image(np.full((8, 8, 3), 255, np.uint8), label="landscape", format="png")
        self.settings = replace(self.settings, left_kind=self._left_kind.value, right_kind=self._right_kind.value)
        self._syncing = False

        def on_controls(_):
            if self._syncing:
                return
            steps = int(self._steps.value)
            try:
                self.resample(method=self._method.value, w_left=float(self._w_left.value),
                              w_right=float(self._w_right.value), gamma=float(self._gamma.value),
                              steps=steps if steps > 0 else None,
                              sampler=None if self._sampler.value == "default" else self._sampler.value,
                              left_kind=self._left_kind.value, right_kind=self._right_kind.value,
                              candidates=int(self._candidates.value),
                              axes=(self._axis0.value, self._axis1.value) if self._axis0.value != self._axis1.value
                              else self.settings.axes)
            except ValueError as e:
                self._status_md.content = f"**error:** {e}"

        for h in (self._method, self._w_left, self._w_right, self._gamma, self._steps, self._sampler, self._left_kind,
                  self._right_kind, self._candidates, self._axis0, self._axis1):
            h.on_update(on_controls)
        self._resample_btn.on_click(lambda _: self.resample())
        self._quantity.on_update(lambda _: self.view is not None and self._update_panels())
        self._step_btn.on_click(lambda _: threading.Thread(target=self._safe(self.step), daemon=True).start())
        self._reset_btn.on_click(lambda _: threading.Thread(target=self._safe(lambda: self.reset(int(self._seed.value))),
                                                            daemon=True).start())
        self._play.on_update(lambda _: self._playing.set() if self._play.value else self._playing.clear())
        self._source.on_update(lambda _: setattr(self.session, "source", self._source.value))
        self._speed.on_update(lambda _: setattr(self, "speed", float(self._speed.value)))

    def _safe(self, fn):
        def run():
            try:
                fn()
            except Exception as e:  # shown in the page; the server keeps running
                self._status_md.content = f"**error:** {type(e).__name__}: {e}"
        return run

    def _sync_controls(self) -> None:
        s = self.settings
        self._syncing = True
        try:
            self._method.value = s.method
            self._w_left.value = s.w_left
            self._w_right.value = s.w_right
            self._gamma.value = s.gamma
            self._steps.value = int(s.steps or 0)
            self._sampler.value = s.sampler or "default"
            self._left_kind.value = s.left_kind
            self._right_kind.value = s.right_kind
            self._candidates.value = int(s.candidates)
        finally:
            self._syncing = False

    def _play_loop(self) -> None:
        while not self._closing.is_set():
            if not self._playing.wait(timeout=0.2):
                continue
            if self.session.done:
                self.pause()
                continue
            self._safe(self.step)()
            self._last_frame_wall = None
