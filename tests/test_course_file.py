"""Course ``.npy`` files are read without running anything stored in them (issue 20, item 1)."""

from __future__ import annotations

import collections
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

import glphong
from glphong.course import read_course_file
from glphong.course_files import COURSE_KEYS
from glphong.errors import SceneFileError

from support.course import small_course_dict


class _RunsCode:
    """Pickles as a call of os.system, as a hostile course file would hold."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


class _CallsEval:
    def __reduce__(self):
        return (eval, ("__import__('os').getpid()",))


def save(path, data):
    np.save(path, data, allow_pickle=True)
    return path


def test_a_file_that_names_os_system_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "ran"
    data = small_course_dict()
    data["verts"] = _RunsCode(marker)
    path = save(tmp_path / "evil.npy", data)
    with pytest.raises(SceneFileError, match=r"evil\.npy: refused to read: the file names \S*system"):
        glphong.load_scene(path)
    assert not marker.exists()


def test_the_command_line_refuses_it_in_one_line_and_runs_nothing(tmp_path):
    marker = tmp_path / "ran"
    path = save(tmp_path / "evil.npy", {"verts": _RunsCode(marker)})
    r = subprocess.run(
        [sys.executable, "-m", "glphong", "render", str(path), "-o", str(tmp_path / "out.png")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode != 0
    assert "refused to read" in r.stderr and "Traceback" not in r.stderr
    assert not marker.exists() and not (tmp_path / "out.png").exists()


@pytest.mark.parametrize(
    "hostile, named",
    [
        (_CallsEval(), "builtins.eval"),
        (collections.OrderedDict(a=1), "collections.OrderedDict"),
        (collections.Counter("ab"), "collections.Counter"),
        (np.ma.masked_array([1, 2]), "numpy.ma"),
    ],
    ids=["eval", "ordereddict", "counter", "masked-array"],
)
def test_every_other_global_is_refused_by_name(tmp_path, hostile, named):
    data = small_course_dict()
    data["n"] = hostile
    path = save(tmp_path / "x.npy", data)
    with pytest.raises(SceneFileError, match="refused to read") as info:
        read_course_file(path)
    assert named in str(info.value)


def test_arrays_scalars_lists_and_dicts_are_read_as_saved(tmp_path):
    data = small_course_dict()
    data.update(
        n=np.int64(7),
        ks=np.float32(0.25),
        extra=[1, 2.5, "x", None, True, (1, 2), {"q": np.arange(3)}, np.array([1, "a"], dtype=object)],
    )
    got = read_course_file(save(tmp_path / "ok.npy", data))
    assert sorted(got) == sorted(data)
    assert got["n"] == 7 and got["n"].dtype == np.int64 and got["ks"] == np.float32(0.25)
    np.testing.assert_array_equal(got["verts"], data["verts"])
    assert got["verts"].dtype == data["verts"].dtype
    assert got["extra"][:6] == [1, 2.5, "x", None, True, (1, 2)]
    np.testing.assert_array_equal(got["extra"][6]["q"], np.arange(3))
    assert got["extra"][7].tolist() == [1, "a"]


def test_a_file_written_by_numpy_1_is_read(tmp_path):
    # NumPy 1's np.save wrote pickle protocol 3 naming numpy.core.multiarray (NumPy 2 names
    # numpy._core.multiarray): written here the same way.
    arr = np.empty((), dtype=object)
    arr[()] = small_course_dict()
    payload = pickle.dumps(arr, protocol=3)
    payload = payload.replace(b"numpy._core.multiarray\n", b"numpy.core.multiarray\n")
    assert b"numpy.core.multiarray\n" in payload
    path = tmp_path / "old.npy"
    with open(path, "wb") as fp:
        np.lib.format.write_array_header_1_0(fp, np.lib.format.header_data_from_array_1_0(arr))
        fp.write(payload)
    got = read_course_file(path)
    np.testing.assert_array_equal(got["face_indices"], small_course_dict()["face_indices"])


def test_the_course_scene_is_read(course_path):
    data = read_course_file(course_path)
    assert set(COURSE_KEYS) <= set(data)
    assert data["verts"].shape[0] == 3 and data["face_indices"].shape[0] == 3


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "not a readable .npy file"),
        (b"\x93NUMPY\x01\x00garbage", "not a readable .npy file"),
        (b"not numpy at all", "not a readable .npy file"),
    ],
    ids=["empty", "bad-header", "not-npy"],
)
def test_a_corrupt_file_is_one_clear_error(tmp_path, content, message):
    path = tmp_path / "bad.npy"
    path.write_bytes(content)
    with pytest.raises(SceneFileError, match=message):
        read_course_file(path)


def test_a_truncated_pickle_is_one_clear_error(tmp_path):
    raw = save(tmp_path / "whole.npy", small_course_dict()).read_bytes()
    path = tmp_path / "cut.npy"
    path.write_bytes(raw[: len(raw) * 2 // 3])
    with pytest.raises(SceneFileError, match="not a readable .npy file"):
        read_course_file(path)


def test_keys_must_be_strings_and_nesting_is_bounded(tmp_path):
    data = small_course_dict()
    data[3] = "x"
    with pytest.raises(SceneFileError, match="key of type int"):
        read_course_file(save(tmp_path / "key.npy", data))
    deep: list = []
    for _ in range(100):
        deep = [deep]
    data = small_course_dict()
    data["extra"] = deep
    with pytest.raises(SceneFileError, match="nests more than"):
        read_course_file(save(tmp_path / "deep.npy", data))


def test_a_plain_array_is_read_without_pickle_and_is_not_a_scene(tmp_path):
    path = tmp_path / "plain.npy"
    np.save(path, np.arange(6.0).reshape(2, 3))
    with pytest.raises(SceneFileError, match="expected a course scene .* got ndarray"):
        read_course_file(path)
