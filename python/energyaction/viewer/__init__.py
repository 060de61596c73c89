"""See an episode: a live web viewer (viser), episode videos and a decision inspector.

- :class:`Viewer` (``energyaction view``): the Bullet scene, the current decision's candidate
  keyposes, x1_hat trajectories and energies in a browser, with live re-sampling controls
  (:mod:`energyaction.viewer.server`).
- :func:`record_episode` (``energyaction record``), :class:`RecordEpisode` (Gymnasium wrapper),
  :class:`FrameRecorder`, :func:`write_video`: MP4/GIF videos with the executor's intermediate
  physics frames (:mod:`energyaction.viewer.recording`).
- :class:`EpisodeSession`, :class:`DecisionSettings`: the viewer's model, usable without a
  browser (:mod:`energyaction.viewer.session`).
"""
from __future__ import annotations

from .recording import EpisodeVideo, FrameRecorder, RecordEpisode, record_episode, tile_images, write_video
from .session import DecisionSettings, DecisionView, EpisodeSession, untrained_models

__all__ = ["Viewer", "record_episode", "RecordEpisode", "FrameRecorder", "write_video", "tile_images", "EpisodeVideo",
           "EpisodeSession", "DecisionSettings", "DecisionView", "untrained_models"]


def __getattr__(name):
    if name == "Viewer":   # viser is imported only when the viewer is used
        from .server import Viewer
        return Viewer
    raise AttributeError(f"module 'energyaction.viewer' has no attribute {name!r}")
