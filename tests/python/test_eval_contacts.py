"""eval.contacts: per-decision arm-arm contact diagnosis on a real Bullet task."""
import numpy as np
import pytest

from energyaction.envs import make_env
from energyaction.eval import contacts
from energyaction.eval.rollout import Decision


class _Scripted:
    """Both hands straight down above the table, ``spacing`` m apart along y (parallel hands)."""

    def __init__(self, spacing):
        self.spacing = spacing

    def act(self, obs, seed):
        hist = np.asarray(obs["history"])[-1]
        a = hist.astype(np.float64).copy()
        a[:3] = [0.40, +self.spacing / 2, 0.20]
        a[8:11] = [0.40, -self.spacing / 2, 0.20]
        return Decision(action=a, steps=1, field_evaluations=0, ms=0.0)


def test_contact_rows_find_hand_contact_and_replay_its_path():
    make = lambda: make_env("coordinated_push_box")  # noqa: E731
    close = contacts.contact_rows(make, _Scripted(0.12), [7_000_001])
    apart = contacts.contact_rows(make, _Scripted(0.40), [7_000_001])
    assert close[0]["contacts"] > 0 and close[0]["contact_steps"] > 0
    assert close[0]["tcp_distance_commanded"] == pytest.approx(0.12)
    # Parallel Panda hands (about 0.21 m across) block each other well before the commanded 0.12 m:
    # the replayed path never gets closer than the hands' width; the first contact is inside it.
    assert 0.17 < close[0]["path_min_tcp_distance"] < 0.26 and close[0]["first_contact_time"] >= 0
    assert all(r["contacts"] == 0 for r in apart) and "path_min_tcp_distance" not in apart[0]
    # The commanded hand-capsule clearance (what E_ee in hand_capsules mode sees) says which is which.
    assert close[0]["hand_clearance_commanded"] < 0 < 0.1 < apart[0]["hand_clearance_commanded"]
    s = contacts.summary(close + apart)
    assert s["episodes"] == 1 and s["episodes_with_contact"] == 1 and s["contacts_by_decision"][0] >= 1
    # Replaying restored the state: the same rollout again gives the same rows.
    assert contacts.contact_rows(make, _Scripted(0.12), [7_000_001]) == close
    md = contacts.markdown([{"method": "scripted", "task": "coordinated_push_box", "summary": s}])
    assert "| scripted | coordinated_push_box | 1/1 |" in md


def test_contacts_cli_reports_bad_input(tmp_path, capsys):
    assert contacts.main(["--models", str(tmp_path / "missing"), "--tasks", "coordinated_push_box"]) == 2
    assert "error:" in capsys.readouterr().err
    with pytest.raises(ValueError, match="episodes"):
        contacts.diagnose(str(tmp_path), ["coordinated_push_box"], ["full"], 0, 1)
