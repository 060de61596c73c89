"""Closed-loop evaluation of trained policies and paper-style reporting."""
from .api import evaluate
from .report import METHOD_LABELS, method_label, summarize, write_report
from .rollout import Decision, EpisodeResult, evaluate_actor, record_from_episodes, rollout

__all__ = ["evaluate", "METHOD_LABELS", "method_label", "summarize", "write_report", "Decision", "EpisodeResult",
           "evaluate_actor", "record_from_episodes", "rollout"]
