"""Demo-file integrity and failure modes (issue 11, items 2, 4 and 5).

* A full disk or read-only folder is a clean OSError naming the path, with nothing left behind
  (HDF5 used to crash with a segfault when a write failed).
* fletcher32 + sha256 content hashes: byte corruption, modified values and modified attributes are
  FileFormatError (a ValueError) naming the file; non-finite or non-numeric arrays are rejected.
* Version-1 files of earlier releases (no hashes) still read, with an IntegrityWarning.
"""
import contextlib
import errno
import os
import subprocess
import sys
import warnings

import h5py
import numpy as np
import pytest

import energyaction
from energyaction import data
from energyaction.data import DemoReader, DemoWriter, Episode

FileFormatError = energyaction.FileFormatError


def make_episode(rng, t=5, images=False):
    obs = {"object_slots": rng.standard_normal((t, 4, 8)).astype(np.float32),
           "task_id": np.full(t, 3, dtype=np.int64)}
    if images:
        obs["front_rgb"] = rng.integers(0, 255, (t, 64, 64, 3), dtype=np.uint8)
    actions = rng.standard_normal((t, 16))
    return Episode(obs=obs, actions=actions, history=data.keypose_history(rng.standard_normal(16), actions),
                   task="push_button", seed=1, arm="left", info={"duration": rng.random(t)})


def write(path, rng, n=3, images=False):
    eps = [make_episode(rng, t=3 + k, images=images) for k in range(n)]
    with DemoWriter(str(path)) as w:
        for e in eps:
            w.add(e)
    return eps


def read_all(path):
    with DemoReader(str(path)) as r:
        return [r.episode(i) for i in range(len(r))]


def same(a, b):
    return (len(a) == len(b) and all(
        np.array_equal(x.actions, y.actions) and np.array_equal(x.history, y.history)
        and all(np.array_equal(x.obs[k], y.obs[k]) for k in x.obs) and x.task == y.task and x.seed == y.seed
        for x, y in zip(a, b)))


# ----------------------------------------------------------------------------- disk full

@contextlib.contextmanager
def small_tmpfs(path, size="400k"):
    """A real 400 KB tmpfs (needs root); skips when it cannot be mounted."""
    os.makedirs(path, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.decode().strip()}); the simulated ENOSPC test covers it")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_disk_full_on_real_tmpfs_is_oserror_naming_path_and_leaves_nothing(tmp_path, rng):
    with small_tmpfs(tmp_path / "small") as small:
        out = small / "demos.h5"
        w = DemoWriter(str(out))
        for _ in range(4):
            w.add(make_episode(rng, t=8, images=True))   # ~400 KB of incompressible images
        with pytest.raises(OSError) as info:
            w.close()
        assert info.value.errno == errno.ENOSPC and str(out) in str(info.value)
        assert os.listdir(small) == []                    # temporary file removed
        write(out, rng, n=1)                              # a small file still fits afterwards
        assert len(read_all(out)) == 1


def test_collect_cli_on_full_tmpfs_prints_one_error_line(tmp_path):
    """The reported crash: ``energyaction collect`` on a 400 KB tmpfs exited 139 (segfault). One
    episode with six 128x128 cameras is about 300 KB here, so a 64 KB tmpfs makes it fail."""
    with small_tmpfs(tmp_path / "small", size="64k") as small:
        out = small / "demos.h5"
        r = subprocess.run([sys.executable, "-m", "energyaction.cli", "collect", "--task", "reach_target",
                            "--episodes", "1", "--out", str(out), "--cameras", "all", "--image-size", "128",
                            "--no-progress"], capture_output=True, text=True, timeout=600)
        assert r.returncode not in (0, -11, 139), r.stderr[-3000:]
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr, r.stderr[-3000:]
        assert len(lines) == 1 and lines[0].startswith("energyaction collect: error:"), r.stderr[-3000:]
        assert str(small) in lines[0]
        assert not any(name.startswith(".") for name in os.listdir(small))  # no temporary files left
        if os.path.isdir(str(out) + ".parts"):
            assert not any(n.endswith(".tmp") or n.startswith(".") for n in os.listdir(str(out) + ".parts"))


def test_simulated_enospc_is_oserror_naming_path(tmp_path, rng, monkeypatch):
    """Same contract without a tmpfs: the write fails with ENOSPC (monkeypatched fsync)."""
    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    out = tmp_path / "demos.h5"
    w = DemoWriter(str(out))
    w.add(make_episode(rng))
    monkeypatch.setattr(data.os, "fsync", full)
    with pytest.raises(OSError) as info:
        w.close()
    monkeypatch.undo()
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(out)
    assert os.listdir(tmp_path) == []


def test_read_only_directory_is_oserror_naming_path(tmp_path, rng):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK) and os.geteuid() == 0:
            # root ignores permission bits: use a read-only bind mount when possible
            r = subprocess.run(["mount", "--bind", "-o", "ro", str(ro), str(ro)], capture_output=True)
            if r.returncode != 0:
                pytest.skip("root ignores permission bits and no read-only bind mount is possible")
            r = subprocess.run(["mount", "-o", "remount,bind,ro", str(ro)], capture_output=True)
        try:
            with pytest.raises(OSError, match="ro"):
                with DemoWriter(str(ro / "d.h5")) as w:
                    w.add(make_episode(rng))
            with pytest.raises(OSError, match="ro"):
                data.atomic_write(ro / "x.json", "{}")
        finally:
            subprocess.run(["umount", str(ro)], capture_output=True)
    finally:
        ro.chmod(0o700)


# ----------------------------------------------------------------------------- integrity

def test_datasets_carry_fletcher32_and_hashes(tmp_path, rng):
    path = tmp_path / "d.h5"
    write(path, rng, images=True)
    with h5py.File(path, "r") as f:
        assert f.attrs["format_version"] == data.FORMAT_VERSION == 2
        assert len(f.attrs["content_sha256"]) == 64
        for name in ("actions", "history", "obs/object_slots", "obs/front_rgb", "info/duration"):
            ds = f[f"data/demo_0/{name}"]
            assert ds.fletcher32 and len(ds.attrs["sha256"]) == 64, name
        assert f["data/demo_0/obs/front_rgb"].compression == "gzip"


def test_modified_values_and_attributes_are_detected(tmp_path, rng):
    path = tmp_path / "d.h5"
    write(path, rng)
    with h5py.File(path, "a") as f:          # a valid HDF5 edit (fletcher32 recomputed by HDF5)
        f["data/demo_1/actions"][0, 0] += 1.0
    with DemoReader(str(path)) as r:
        with pytest.raises(FileFormatError, match=r"d\.h5: data/demo_1/actions: content hash mismatch"):
            r.episode(1)
    path2 = tmp_path / "e.h5"
    write(path2, rng)
    with h5py.File(path2, "a") as f:
        f["data/demo_0"].attrs["task"] = "close_drawer"
    with pytest.raises(FileFormatError, match=r"e\.h5: content hash mismatch"):
        DemoReader(str(path2))


def test_random_byte_corruption_is_detected_or_harmless(tmp_path, rng):
    """The audit's case: overwritten bytes either raise FileFormatError naming the file or leave
    every array identical; never altered data, never a crash (checked in a subprocess)."""
    path = tmp_path / "d.h5"
    write(path, rng, n=3, images=True)
    code = f"""
import numpy as np, shutil, sys, warnings
sys.path.insert(0, {os.path.dirname(__file__)!r})
from test_data_integrity import read_all, same
import energyaction
orig = read_all({str(path)!r})
size = __import__('os').path.getsize({str(path)!r})
rng = np.random.default_rng(0)
detected = harmless = 0
for trial in range(60):
    bad = {str(tmp_path / 'bad.h5')!r}
    shutil.copy({str(path)!r}, bad)
    off = int(rng.integers(0, size - 20))
    with open(bad, 'r+b') as fh:
        fh.seek(off)
        fh.write(rng.integers(0, 256, 20, dtype=np.uint8).tobytes())
    try:
        got = read_all(bad)
    except energyaction.FileFormatError as e:
        assert 'bad.h5' in str(e), e
        detected += 1
        continue
    assert same(orig, got), f"offset {{off}}: altered data read without an error"
    harmless += 1
print('detected', detected, 'harmless', harmless)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert "detected" in r.stdout


def _write_raw(path, actions, history=None, version=2, hashes=True, obs=None):
    """A hand-made file in the on-disk layout (optionally with valid hashes)."""
    with h5py.File(path, "w") as f:
        f.attrs["format"] = data.FORMAT_NAME
        f.attrs["format_version"] = version
        g = f.create_group("data")
        g.attrs["num_demos"] = 1
        g.attrs["total"] = len(actions)
        d = g.create_group("demo_0")
        d.attrs.update(task="push_button", seed=0, arm="left")
        t = len(actions)
        arrays = {"actions": actions, "history": np.zeros((t, 3, 16)) if history is None else history,
                  "obs/object_slots": np.zeros((t, 2, 3), np.float32) if obs is None else obs}
        for name, value in arrays.items():
            ds = d.create_dataset(name, data=value)
            if hashes:
                ds.attrs["sha256"] = data._array_sha256(np.asarray(value))
        if hashes:
            f.attrs["content_sha256"] = data._content_sha256(f)


def test_reader_rejects_nan_string_and_wrong_dtypes(tmp_path):
    nan = np.zeros((2, 16))
    nan[1, 3] = np.nan
    _write_raw(tmp_path / "nan.h5", nan)
    with DemoReader(str(tmp_path / "nan.h5")) as r:
        with pytest.raises(FileFormatError, match=r"nan\.h5: data/demo_0/actions: non-finite"):
            r.episode(0)
    obs = np.zeros((2, 2, 3), np.float32)
    obs[0, 0, 0] = np.inf
    _write_raw(tmp_path / "inf_obs.h5", np.zeros((2, 16)), obs=obs)
    with DemoReader(str(tmp_path / "inf_obs.h5")) as r:
        with pytest.raises(FileFormatError, match=r"inf_obs\.h5: data/demo_0/obs/object_slots: non-finite"):
            r.samples()
    strings = np.array([["a"] * 16] * 2, dtype="S4")
    _write_raw(tmp_path / "str.h5", strings)
    with pytest.raises(FileFormatError, match=r"str\.h5: data/demo_0/actions: expected a floating-point"):
        DemoReader(str(tmp_path / "str.h5"))
    _write_raw(tmp_path / "int.h5", np.zeros((2, 16), np.int64))
    with pytest.raises(FileFormatError, match="floating-point"):
        DemoReader(str(tmp_path / "int.h5"))


def test_stray_exception_types_are_file_format_errors(tmp_path):
    """Corrupt structure used to raise AttributeError / TypeError (issue 11, item 5)."""
    _write_raw(tmp_path / "a.h5", np.zeros((2, 16)))
    with h5py.File(tmp_path / "a.h5", "a") as f:       # 'actions' a group instead of a dataset
        del f["data/demo_0/actions"]
        f["data/demo_0"].create_group("actions")
    with pytest.raises(FileFormatError, match=r"a\.h5: data/demo_0/actions: expected a dataset"):
        DemoReader(str(tmp_path / "a.h5"))
    _write_raw(tmp_path / "b.h5", np.zeros((2, 16)))
    with h5py.File(tmp_path / "b.h5", "a") as f:       # 'info' a dataset instead of a group
        f["data/demo_0"].create_dataset("info", data=np.zeros(2))
    with pytest.raises(FileFormatError, match=r"b\.h5: data/demo_0/info: expected a group"):
        DemoReader(str(tmp_path / "b.h5"))
    _write_raw(tmp_path / "c.h5", np.zeros((2, 16)))
    with h5py.File(tmp_path / "c.h5", "a") as f:
        f["data"].attrs["num_demos"] = "many"
    with pytest.raises(FileFormatError, match=r"c\.h5"):
        DemoReader(str(tmp_path / "c.h5"))
    with pytest.raises(FileFormatError, match="is a directory"):
        DemoReader(str(tmp_path))
    assert issubclass(FileFormatError, ValueError)


def test_version_1_files_still_read_with_a_warning(tmp_path):
    a = np.arange(32.0).reshape(2, 16)
    _write_raw(tmp_path / "v1.h5", a, version=1, hashes=False)
    with pytest.warns(energyaction.IntegrityWarning, match=r"v1\.h5.*not verified"):
        r = DemoReader(str(tmp_path / "v1.h5"))
    with r:
        np.testing.assert_array_equal(r.episode(0).actions, a)
    _write_raw(tmp_path / "stripped.h5", a, version=2, hashes=False)   # v2 without hashes: tampered
    with pytest.raises(FileFormatError, match=r"stripped\.h5: missing attribute 'content_sha256'"):
        DemoReader(str(tmp_path / "stripped.h5"))
