"""Regression (issue 11, item 1): URDF numbers urdfdom cannot parse ("nan", "inf", "1e400") or that
are non-positive are errors naming the file, the link and the attribute -- the same ValueError through
``sim`` (Scene, DualPandaScene) and ``kinematics`` -- instead of being dropped or zeroed (a NaN mass
used to be accepted and ``Scene.step`` then segfaulted)."""
import subprocess
import sys
import textwrap

import pytest

from energyaction import assets, kinematics, sim

PANDA = assets.path("robots/panda.urdf")


def _doc(mass="1", ixx="1e-3", geometry="<box size='0.1 0.1 0.1'/>"):
    return ("<robot name='r'><link name='base'/><link name='arm'><inertial><mass value='" + mass + "'/>"
            "<inertia ixx='" + ixx + "' ixy='0' ixz='0' iyy='1e-3' iyz='0' izz='1e-3'/></inertial>"
            "<collision><geometry>" + geometry + "</geometry></collision></link>"
            "<joint name='j' type='revolute'><parent link='base'/><child link='arm'/><axis xyz='0 0 1'/>"
            "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>")


BAD = [
    (dict(mass="nan"), "mass"), (dict(mass="inf"), "mass"), (dict(mass="-1"), "mass"),
    (dict(mass="1e400"), "mass"), (dict(ixx="nan"), "ixx"), (dict(ixx="-1"), "ixx"),
    (dict(ixx="0"), "positive definite"),
    (dict(geometry="<box size='-1 0 nan'/>"), "size"), (dict(geometry="<box size='-1 0.1 0.1'/>"), "size"),
    (dict(geometry="<sphere radius='nan'/>"), "radius"), (dict(geometry="<sphere radius='0'/>"), "radius"),
    (dict(geometry="<cylinder radius='0.1' length='nan'/>"), "length"),
    (dict(geometry="<cylinder radius='0.1' length='-1'/>"), "length"),
]


@pytest.mark.parametrize("fields,attribute", BAD)
def test_bad_values_raise_value_error_in_sim_and_kinematics(tmp_path, fields, attribute):
    path = tmp_path / "bad.urdf"
    path.write_text(_doc(**fields))
    s = sim.Scene()
    with pytest.raises(ValueError, match=rf"bad\.urdf.*link 'arm'.*{attribute}"):
        s.load_urdf(str(path))
    with pytest.raises(ValueError, match=rf"bad\.urdf.*link 'arm'.*{attribute}"):
        kinematics.Chain.from_urdf(str(path), "base", "arm")
    with pytest.raises(ValueError, match=rf"link 'arm'.*{attribute}"):
        kinematics.Chain.from_urdf_string(path.read_text(), "base", "arm", "bad.urdf")


def test_good_and_massless_documents_load(tmp_path):
    for name, text in (("ok.urdf", _doc()), ("massless.urdf", _doc(mass="0", ixx="0"))):
        path = tmp_path / name
        path.write_text(text)
        s = sim.Scene()
        s.load_urdf(str(path), fixed_base=True)
        s.step()
        kinematics.Chain.from_urdf(str(path), "base", "arm")


def test_malformed_urdf_is_value_error_through_kinematics_too(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(ValueError, match=r"bad\.urdf.*malformed"):
        kinematics.Chain.from_urdf(str(bad), "a", "a")
    with pytest.raises(ValueError, match=r"bad\.urdf.*malformed"):
        sim.Scene().load_urdf(str(bad))


@pytest.mark.parametrize("value", ["nan", "-1"])
def test_dual_panda_scene_rejects_nan_mass_without_crashing(tmp_path, value):
    """The reported crash: a Panda URDF with ``mass value="nan"`` through DualPandaScene, then step.
    Run in a subprocess so a segfault fails this test instead of killing the run."""
    text = open(PANDA).read().replace('<mass value="4.970684"/>', f'<mass value="{value}"/>', 1)
    assert value in text
    path = tmp_path / "panda_bad.urdf"
    path.write_text(text)
    code = textwrap.dedent(f"""
        from energyaction import sim
        try:
            scene = sim.DualPandaScene(urdf_path={str(path)!r})
        except ValueError as e:
            print("VALUEERROR", e)
        else:
            scene.scene.step()
            print("LOADED")
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "VALUEERROR" in r.stdout and "panda_bad.urdf" in r.stdout and "mass" in r.stdout, r.stdout


def test_bad_urdf_is_file_format_error_with_one_message_in_sim_and_kinematics(tmp_path):
    """Issue 13: one URDF loader (C++ cpp/urdf) behind both layers: the same error type
    (errors.FileFormatError, a ValueError) and the same message for the same bad file."""
    from energyaction.errors import FileFormatError
    path = tmp_path / "bad.urdf"
    path.write_text(_doc(geometry="<capsule radius='0.1' length='-1'/>"))
    with pytest.raises(FileFormatError) as from_sim:
        sim.Scene().load_urdf(str(path))
    with pytest.raises(FileFormatError) as from_chain:
        kinematics.Chain.from_urdf(str(path), "base", "arm")
    assert str(from_sim.value) == str(from_chain.value)
    assert "bad.urdf" in str(from_sim.value) and "length" in str(from_sim.value)


def test_joint_types_share_one_enum():
    s = sim.Scene()
    b = s.load_urdf(PANDA, fixed_base=True)
    assert s.joint_info(b, 7).type == "prismatic"
    assert kinematics.panda("left", tip="panda_leftfinger").joint_types[-1] == "prismatic"
    from energyaction import _core
    assert _core.sim.JointType is _core.kinematics.JointType
