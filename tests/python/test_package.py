import energyaction


def test_import_and_version():
    assert energyaction.__version__ == energyaction._core.__version__
    assert isinstance(energyaction.with_egl, bool)


def test_arm_bases_have_one_source():
    """The dual-arm layout's base offset lives in cpp/common/dual_arm_layout.hpp; Python takes it from
    _core through energyaction.action, and no module of the package writes the number itself."""
    import io
    import tokenize
    from pathlib import Path

    import numpy as np

    from energyaction import action, kinematics
    from energyaction.policies import features
    from energyaction.tasks import poses
    from energyaction.train import data

    y = float(energyaction._core.kinematics.dual_arm_base_y)
    np.testing.assert_array_equal(action.LEFT_BASE, [0.0, y, 0.0])
    np.testing.assert_array_equal(action.RIGHT_BASE, [0.0, -y, 0.0])
    assert kinematics.DUAL_ARM_BASE_Y == y and features.ARM_BASES is action.ARM_BASES
    assert poses.ARM_Y == {"left": y, "right": -y} and data._BASES == (action.LEFT_BASE, action.RIGHT_BASE)
    np.testing.assert_allclose(kinematics.dual_arm_base_pose("right")[:3, 3], action.RIGHT_BASE)
    literal = []
    for path in Path(energyaction.__file__).parent.rglob("*.py"):
        for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
            if tok.type == tokenize.NUMBER and tok.string.rstrip("0") in ("0.37", ".37"):
                literal.append(f"{path.name}:{tok.start[0]}")
    assert not literal, f"arm base offset written as a literal (use energyaction.action's bases): {literal}"
