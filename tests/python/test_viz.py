"""energyaction.viz: landscape plot with a trajectory overlay writes a non-empty PNG (Agg)."""
import os

import numpy as np
import pytest

import energyaction.denoise as dn
from energyaction import action, compose, energy, kinematics, viz


@pytest.fixture(scope="module")
def parts():
    codec = action.BimanualCodec()
    down = [1.0, 0.0, 0.0, 0.0]
    a = np.array([0.5, 0.06, 0.3, *down, 1.0, 0.5, -0.06, 0.3, *down, 1.0])
    x = codec.encode(a)
    left = dn.GaussianField(x[:10], 0.05 ** 2 * np.eye(10))
    right = dn.GaussianField(x[10:], 0.05 ** 2 * np.eye(10))
    coord = energy.CoordinationEnergy()
    total = energy.TotalEnergy(energy.CompositionalEnergy(left, right), coord, codec)
    cond = energy.guided_condition(np.zeros((1, 0)), energy.pad_history(a[None]),
                                   np.concatenate([kinematics.HOME_Q, kinematics.HOME_Q]))[0]
    L = energy.landscape(total, a, cond, "left.y", np.linspace(-0.1, 0.2, 12), "right.y", np.linspace(-0.2, 0.1, 10))
    return compose.ComposedField(left, right), coord, total, cond, L


def test_plot_writes_png_with_sampler_trajectories(parts, tmp_path):
    comp, coord, total, cond, L = parts
    r = dn.sample_flow(energy.GuidedField(comp, coord), 5, cond=cond, batch_size=3, return_trajectory=True)
    path = tmp_path / "sub" / "landscape.png"
    fig = viz.plot_energy_landscape(L, "total", trajectory=r, row=1, path=str(path))
    assert fig is not None
    data = path.read_bytes()
    assert len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in os.listdir(path.parent) if p.startswith(".tmp_")]
    ea = energy.sample_early_stop(comp, total, energy_cond=cond, tau_low=-1e300, k_max=4, batch_size=2)
    viz.plot_energy_landscape(L, "ee", trajectory=ea, row=0, path=str(tmp_path / "ee.png"), log=True)
    assert (tmp_path / "ee.png").stat().st_size > 1000
    xy = viz.trajectory_coordinates(ea, 1, 9, row=0)
    assert xy.shape == (5, 2)
    np.testing.assert_allclose(xy[-1], total.codec.decode(ea.samples[0])[[1, 9]])


def test_plot_bad_arguments(parts):
    _, _, _, _, L = parts
    with pytest.raises(ValueError, match=r"^quantity:"):
        viz.plot_energy_landscape(L, "speed")
    with pytest.raises(ValueError, match=r"^trajectory:"):
        viz.plot_energy_landscape(L, trajectory=np.zeros((4, 7)))
    with pytest.raises(ValueError, match=r"^landscape:"):
        viz.plot_energy_landscape("L")
    with pytest.raises(ValueError, match=r"^levels:"):
        viz.plot_energy_landscape(L, levels=1)
