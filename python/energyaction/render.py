"""Headless cameras: EGL OpenGL rendering, pinhole cameras, camera rigs, point clouds and PNG files.

Conventions
-----------
* Camera frame (OpenCV): x right, y down, z forward. ``world_from_camera`` is a 4x4 rigid transform.
* Pixel (u, v) = (column, row); image row 0 is the top; the centre of pixel (i, j) is at u = i, v = j,
  so ``u = fx * x / z + cx`` and ``v = fy * y / z + cy``.
* ``rgb``: (H, W, 3) uint8. ``depth``: (H, W) float32, z-depth along the optical axis in metres
  (exact per-fragment camera z, not the nonlinear depth buffer); 0 where nothing lies between
  near and far. ``segmentation``: (H, W) int32 ``VisualInstance.segmentation_id``; -1 = background.
* Depth PNGs are 16-bit millimetres (0 = no depth).

EGL: ``Renderer(platform=...)`` with ``"auto"`` (a hardware EGL device, else Mesa surfaceless),
``"device"``, ``"surfaceless"`` or ``"none"`` (cameras disabled); the environment variables
``EA_EGL_PLATFORM`` and ``EA_EGL_DEVICE`` set the defaults.
"""
from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from . import _core

_r = _core.render

ShapeType = _r.ShapeType
TriangleMesh = _r.TriangleMesh
VisualInstance = _r.VisualInstance
Intrinsics = _r.Intrinsics
Camera = _r.Camera
CameraMount = _r.CameraMount
CameraRig = _r.CameraRig
look_at = _r.look_at
standard_camera_rig = _r.standard_camera_rig
built_with_egl = _r.built_with_egl
NO_EGL_MESSAGE: str = _r.NO_EGL_MESSAGE
#: The six RLBench2-like camera names of :func:`standard_camera_rig`.
STANDARD_CAMERAS: tuple = tuple(_r.standard_camera_names())

__all__ = [
    "ShapeType", "TriangleMesh", "VisualInstance", "Intrinsics", "Camera", "CameraMount", "CameraRig",
    "CameraImages", "PointCloud", "Renderer", "look_at", "standard_camera_rig", "STANDARD_CAMERAS",
    "built_with_egl", "egl_unavailable_reason", "shared_renderer", "point_cloud_from_depth", "point_cloud_from_images",
    "fuse_point_clouds", "fused_point_cloud", "encode_png", "decode_png", "write_png", "read_png", "depth_to_millimetres",
    "millimetres_to_depth", "encode_depth_png", "write_depth_png", "read_depth_png",
]


@dataclass(frozen=True)
class CameraImages:
    """Images of one camera (row 0 = top); a channel that was not requested is None.

    rgb: (H, W, 3) uint8. depth: (H, W) float32 metres, 0 = background.
    segmentation: (H, W) int32 ids, -1 = background. camera: the posed camera that saw them.
    """

    rgb: Optional[np.ndarray]
    depth: Optional[np.ndarray]
    segmentation: Optional[np.ndarray]
    camera: Camera


@dataclass(frozen=True)
class PointCloud:
    """N world points (float64, metres) with optional colours (N, 3) uint8 and ids (N,) int32."""

    points: np.ndarray
    colors: Optional[np.ndarray] = None
    segmentation: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return int(self.points.shape[0])


def _sequence(value, name: str, kind: type) -> list:
    if isinstance(value, kind):
        raise ValueError(f"{name}: expected a sequence of {kind.__name__}, got a single {kind.__name__}")
    try:
        items = list(value)
    except TypeError:
        raise ValueError(f"{name}: expected a sequence of {kind.__name__}, got {type(value).__name__}") from None
    for i, item in enumerate(items):
        if not isinstance(item, kind):
            raise ValueError(f"{name}[{i}]: expected {kind.__name__}, got {type(item).__name__}")
    return items


class Renderer:
    """One headless OpenGL context (EGL) that renders :class:`VisualInstance` lists from cameras.

    Raises RuntimeError when no EGL context can be created (or the build has no EGL, or
    ``platform="none"``). Static geometry is uploaded once and cached; all cameras of one call
    are drawn in one framebuffer.
    """

    def __init__(self, platform: Optional[str] = None, device_index: int = -1,
                 background_rgb: Sequence[float] = (0.0, 0.0, 0.0)):
        if platform is not None and platform not in ("auto", "device", "surfaceless", "none"):
            raise ValueError(f"platform: expected 'auto', 'device', 'surfaceless' or 'none', got {platform!r}")
        if int(device_index) < -1:
            raise ValueError(f"device_index: expected an index >= -1, got {device_index}")
        background = np.asarray(background_rgb, dtype=np.float64)
        if background.shape != (3,) or not np.all(np.isfinite(background)):
            raise ValueError(f"background_rgb: expected 3 finite values in [0, 1], got {background_rgb!r}")
        self._impl = _r.Renderer(platform=platform or "", device_index=int(device_index),
                                 background_rgb=background.astype(np.float32))

    @property
    def info(self) -> dict:
        """platform, device_index, egl_vendor, gl_vendor, gl_renderer, gl_version, max_framebuffer_size."""
        return self._impl.info

    @property
    def cached_mesh_count(self) -> int:
        return self._impl.cached_mesh_count

    def render(self, instances: Sequence[VisualInstance], cameras: Sequence[Camera], rgb: bool = True,
               depth: bool = True, segmentation: bool = True) -> list:
        """Renders ``instances`` from each camera; returns one :class:`CameraImages` per camera."""
        instances = _sequence(instances, "instances", VisualInstance)
        cameras = _sequence(cameras, "cameras", Camera)
        outputs = self._impl.render(instances=instances, cameras=cameras, rgb=bool(rgb), depth=bool(depth),
                                    segmentation=bool(segmentation))
        return [CameraImages(c, d, s, cam) for (c, d, s), cam in zip(outputs, cameras)]


_PROBE: dict = {}
_SHARED: dict = {}
_SHARED_LOCK = threading.Lock()


def shared_renderer() -> Renderer:
    """The process-wide :class:`Renderer` (created on first use with the environment's EGL settings),
    shared by every scene so that a process holds one OpenGL context. Raises RuntimeError without EGL."""
    with _SHARED_LOCK:
        if "renderer" not in _SHARED:
            _SHARED["renderer"] = Renderer()
        return _SHARED["renderer"]


def egl_unavailable_reason() -> Optional[str]:
    """None if a Renderer can be created here (probed once per process with :func:`shared_renderer`),
    else why not."""
    if "reason" not in _PROBE:
        try:
            shared_renderer()
            _PROBE["reason"] = None
        except RuntimeError as error:
            _PROBE["reason"] = str(error)
    return _PROBE["reason"]


def _image_array(image, name: str, shape: tuple, dtype) -> np.ndarray:
    a = np.asarray(image)
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if a.dtype != dtype:
        if dtype == np.float32 and np.issubdtype(a.dtype, np.floating):
            return np.ascontiguousarray(a, dtype=np.float32)
        if dtype == np.int32 and np.issubdtype(a.dtype, np.integer):
            return np.ascontiguousarray(a, dtype=np.int32)
        raise ValueError(f"{name}: expected dtype {np.dtype(dtype).name}, got {a.dtype}")
    return np.ascontiguousarray(a)


def point_cloud_from_depth(camera: Camera, depth, rgb=None, segmentation=None) -> PointCloud:
    """World-frame points of every pixel with finite depth > 0 (row-major pixel order).

    depth: (H, W) float metres of ``camera``; rgb: (H, W, 3) uint8 or None; segmentation: (H, W) int or None.
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera: expected Camera, got {type(camera).__name__}")
    hw = (camera.intrinsics.height, camera.intrinsics.width)
    depth = _image_array(depth, "depth", hw, np.float32)
    if rgb is not None:
        rgb = _image_array(rgb, "rgb", hw + (3,), np.uint8)
    if segmentation is not None:
        segmentation = _image_array(segmentation, "segmentation", hw, np.int32)
    points, colors, ids = _r.point_cloud_from_depth(camera=camera, depth=depth, rgb=rgb, segmentation=segmentation)
    return PointCloud(points, colors, ids)


def point_cloud_from_images(images: CameraImages) -> PointCloud:
    """:func:`point_cloud_from_depth` of rendered :class:`CameraImages` (colour/ids when rendered)."""
    if images.depth is None:
        raise ValueError("images: depth was not rendered")
    return point_cloud_from_depth(images.camera, images.depth, images.rgb, images.segmentation)


def fuse_point_clouds(clouds: Sequence[PointCloud], crop_min=None, crop_max=None, voxel_size: float = 0.0,
                      num_points: int = 0, seed: int = 0) -> PointCloud:
    """Concatenate, crop to [crop_min, crop_max] (world, m), voxel downsample, resample to num_points.

    Voxel downsampling keeps, per occupied voxel of edge ``voxel_size`` (m), the input point nearest
    to the voxel's centroid. ``num_points > 0`` returns exactly that many points: a seeded random
    subset, or all points followed by seeded repeats when fewer remain (zero points: zeros with
    colour 0 and id -1). Colours / ids are kept only if every cloud has them.
    """
    clouds = _sequence(clouds, "clouds", PointCloud)
    lo = np.full(3, -np.inf) if crop_min is None else np.asarray(crop_min, dtype=np.float64)
    hi = np.full(3, np.inf) if crop_max is None else np.asarray(crop_max, dtype=np.float64)
    if lo.shape != (3,) or np.isnan(lo).any():
        raise ValueError(f"crop_min: expected 3 values without NaN, got {crop_min!r}")
    if hi.shape != (3,) or np.isnan(hi).any():
        raise ValueError(f"crop_max: expected 3 values without NaN, got {crop_max!r}")
    if not (np.isfinite(voxel_size) and voxel_size >= 0):
        raise ValueError(f"voxel_size: expected a finite value >= 0, got {voxel_size}")
    if int(num_points) < 0:
        raise ValueError(f"num_points: expected >= 0, got {num_points}")
    if int(seed) < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed}")
    packed = []
    for i, c in enumerate(clouds):
        points = np.asarray(c.points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"clouds[{i}].points: expected shape (N, 3), got {points.shape}")
        colors = None if c.colors is None else np.ascontiguousarray(c.colors, dtype=np.uint8)
        ids = None if c.segmentation is None else np.asarray(c.segmentation, dtype=np.int32)
        packed.append((points, colors, ids))
    points, colors, ids = _r.fuse_point_clouds(clouds=packed, crop_min=lo, crop_max=hi, voxel_size=float(voxel_size),
                                               num_points=int(num_points), seed=int(seed))
    return PointCloud(points, colors, ids)


def fused_point_cloud(images: Sequence[CameraImages], crop_min=None, crop_max=None, voxel_size: float = 0.0,
                      num_points: int = 0, seed: int = 0) -> PointCloud:
    """World point cloud of several cameras' images (see :func:`fuse_point_clouds` for the options)."""
    images = _sequence(images, "images", CameraImages)
    return fuse_point_clouds([point_cloud_from_images(im) for im in images], crop_min=crop_min, crop_max=crop_max,
                             voxel_size=voxel_size, num_points=num_points, seed=seed)


def _png_image(image) -> np.ndarray:
    a = np.asarray(image)
    if a.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"image: expected dtype uint8 or uint16, got {a.dtype}")
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 3, 4)) or a.size == 0:
        raise ValueError(f"image: expected shape (H, W) or (H, W, C) with C in (1, 3, 4), got {a.shape}")
    return np.ascontiguousarray(a)


def _compression(compression: int) -> int:
    if not 0 <= int(compression) <= 9:
        raise ValueError(f"compression: expected 0..9, got {compression}")
    return int(compression)


def encode_png(image, compression: int = 3) -> bytes:
    """PNG bytes of an (H, W) / (H, W, 3 RGB) / (H, W, 4 RGBA) uint8 or uint16 image."""
    return _r.encode_png(image=_png_image(image), compression=_compression(compression))


def decode_png(data: bytes) -> np.ndarray:
    """Image array (RGB(A) channel order, 8 or 16 bit as stored) from PNG bytes."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ValueError(f"data: expected bytes, got {type(data).__name__}")
    return _r.decode_png(data=bytes(data))


def write_png(path, image, compression: int = 3) -> None:
    """Writes ``image`` (see :func:`encode_png`) to ``path`` atomically (temporary file + rename)."""
    _r.write_png(path=os.fspath(path), image=_png_image(image), compression=_compression(compression))


def read_png(path) -> np.ndarray:
    """Image array from a PNG file (see :func:`decode_png`)."""
    return _r.read_png(path=os.fspath(path))


def depth_to_millimetres(depth) -> np.ndarray:
    """(H, W) uint16 millimetres: round(1000 * depth); non-finite / <= 0 → 0; clipped at 65535."""
    d = np.asarray(depth)
    if d.ndim != 2 or d.size == 0 or not np.issubdtype(d.dtype, np.floating):
        raise ValueError(f"depth: expected a non-empty (H, W) float array, got shape {d.shape} dtype {d.dtype}")
    return _r.depth_to_millimetres(depth=np.ascontiguousarray(d, dtype=np.float32))


def millimetres_to_depth(millimetres) -> np.ndarray:
    """(H, W) float32 metres from uint16 millimetres (0 stays 0)."""
    mm = np.asarray(millimetres)
    if mm.dtype != np.uint16 or mm.ndim != 2:
        raise ValueError(f"millimetres: expected an (H, W) uint16 array, got shape {mm.shape} dtype {mm.dtype}")
    return mm.astype(np.float32) * np.float32(0.001)


def encode_depth_png(depth, compression: int = 3) -> bytes:
    """16-bit PNG (millimetres) of a depth image in metres."""
    return encode_png(depth_to_millimetres(depth), compression)


def write_depth_png(path, depth, compression: int = 3) -> None:
    """Writes a depth image (m) as a 16-bit millimetre PNG, atomically."""
    write_png(path, depth_to_millimetres(depth), compression)


def read_depth_png(path) -> np.ndarray:
    """Depth (H, W) float32 metres from a 16-bit millimetre PNG."""
    return millimetres_to_depth(read_png(path))
