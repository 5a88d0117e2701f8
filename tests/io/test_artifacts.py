"""Tests for pipeline.io.artifacts: atomic writes, typed save/load, content hashes."""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.io import artifacts


def leftovers(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.name.startswith("."))


def current_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# --- atomic writes -----------------------------------------------------------------------------


def test_atomic_path_replaces_only_on_success(tmp_path):
    path = tmp_path / "sub" / "a.txt"
    with artifacts.atomic_path(path) as tmp:
        assert tmp.parent == path.parent and tmp.name.startswith(".a.txt.")
        assert tmp.name.endswith(".tmp")
        tmp.write_text("new")
        assert not path.exists()  # nothing visible until the block ends
    assert path.read_text() == "new"
    assert leftovers(path.parent) == []


def test_exception_inside_atomic_path_keeps_old_file(tmp_path):
    path = tmp_path / "a.json"
    path.write_text("old")
    with pytest.raises(RuntimeError, match="stop"), artifacts.atomic_path(path) as tmp:
        tmp.write_text("half-writ")
        raise RuntimeError("stop")
    assert path.read_text() == "old"
    assert leftovers(tmp_path) == []


def test_exception_before_any_file_creates_nothing(tmp_path):
    path = tmp_path / "new.parquet"
    with pytest.raises(AttributeError):
        artifacts.save(path, "not a table")  # str has no .to_parquet
    assert list(tmp_path.iterdir()) == []


def test_written_files_follow_the_umask(tmp_path):
    """mkstemp makes 0600 files; an artifact must be as readable as any file written normally."""
    mask = current_umask()
    artifacts.write_text(tmp_path / "a.txt", "x")
    artifacts.write_parquet(tmp_path / "t.parquet", pd.DataFrame({"a": [1]}))
    artifacts.write_directory(tmp_path / "d", {"f.bin": b"1"})
    normal = tmp_path / "normal.txt"
    normal.write_text("x")
    expected = stat.S_IMODE(normal.stat().st_mode)
    assert expected == 0o666 & ~mask
    for name in ("a.txt", "t.parquet"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == expected, name
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o777 & ~mask


# --- parquet -----------------------------------------------------------------------------------


def test_parquet_round_trip(tmp_path):
    table = pd.DataFrame({
        "sample": np.arange(4, dtype=np.int64),
        "t": np.arange(4) / 9.0,
        "S1": [0.438, np.nan, 5.0, 0.0],
        "name": ["a", "b", "c", "d"],
        "action": pd.Categorical(["Move-Forward", "Sharp-Right-Turn", "Move-Forward",
                                  "Move-Forward"],
                                 categories=["Move-Forward", "Slight-Right-Turn",
                                             "Sharp-Right-Turn"]),
    })
    path = tmp_path / "t.parquet"
    artifacts.save(path, table)
    back = artifacts.load(path)
    pd.testing.assert_frame_equal(back, table)
    # Unused categories and their order survive (the confusion matrices rely on them).
    assert list(back["action"].cat.categories) == list(table["action"].cat.categories)


def test_parquet_float32_list_column(tmp_path):
    vectors = [np.array([1.5, 2.25], dtype=np.float32), np.array([], dtype=np.float32),
               np.array([np.float32(1e-3)], dtype=np.float32)]
    table = pd.DataFrame({"id": [1, 2, 3], "v": vectors})
    path = tmp_path / "lists.parquet"
    artifacts.save(path, table)
    back = artifacts.load(path)
    assert back["id"].tolist() == [1, 2, 3]
    for got, want in zip(back["v"], vectors, strict=True):
        assert got.dtype == np.float32
        np.testing.assert_array_equal(got, want)


def test_parquet_bytes_are_deterministic(tmp_path):
    table = pd.DataFrame({"a": [3, 1, 2], "b": ["x", "y", "z"]})
    artifacts.save(tmp_path / "1.parquet", table)
    artifacts.save(tmp_path / "2.parquet", table)
    assert (tmp_path / "1.parquet").read_bytes() == (tmp_path / "2.parquet").read_bytes()


# --- json --------------------------------------------------------------------------------------


def test_json_converts_numpy_and_non_finite(tmp_path):
    value = {
        "nan": float("nan"),
        "inf": -math.inf,
        "np_nan": np.float64("nan"),
        "i": np.int64(7),
        "f32": np.float32(0.5),
        "b": np.bool_(True),
        "array": np.array([[1, 2], [3, 4]], dtype=np.int32),
        "farray": np.array([0.25, np.nan]),
        "tuple": (1, "a"),
        "nested": [{"x": np.float64(1.5)}],
        3: "int key",
    }
    path = tmp_path / "v.json"
    artifacts.save(path, value)
    back = artifacts.load(path)
    assert back == {
        "nan": None, "inf": None, "np_nan": None, "i": 7, "f32": 0.5, "b": True,
        "array": [[1, 2], [3, 4]], "farray": [0.25, None], "tuple": [1, "a"],
        "nested": [{"x": 1.5}], "3": "int key",
    }
    assert type(back["i"]) is int and type(back["b"]) is bool
    assert "NaN" not in path.read_text() and "Infinity" not in path.read_text()


def test_json_is_deterministic_and_sorted(tmp_path):
    a = {"b": 1, "a": {"z": 2, "y": [3, {"d": 4, "c": 5}]}}
    b = {"a": {"y": [3, {"c": 5, "d": 4}], "z": 2}, "b": 1}
    artifacts.write_json(tmp_path / "a.json", a)
    artifacts.write_json(tmp_path / "b.json", b)
    text = (tmp_path / "a.json").read_text()
    assert text == (tmp_path / "b.json").read_text()
    assert text.endswith("\n")
    assert text.index('"a"') < text.index('"b"') and text.index('"c"') < text.index('"d"')
    assert json.loads(text) == a


def test_json_floats_round_trip_exactly(tmp_path):
    values = [0.1, 1 / 3, 5.456e-300, 2.0**53 + 1]
    artifacts.write_json(tmp_path / "f.json", values)
    assert artifacts.read_json(tmp_path / "f.json") == values


def test_unserialisable_json_leaves_old_file(tmp_path):
    path = tmp_path / "a.json"
    artifacts.write_json(path, {"ok": 1})
    before = path.read_bytes()
    with pytest.raises(TypeError):
        artifacts.write_json(path, {"path": Path("x")})
    assert path.read_bytes() == before
    assert leftovers(tmp_path) == []


# --- folders -----------------------------------------------------------------------------------


def test_write_directory_replaces_whole_folder(tmp_path):
    path = tmp_path / "models"
    artifacts.save(path, {"a.npz": b"1", "b.json": b"{}"})
    assert sorted(p.name for p in path.iterdir()) == ["a.npz", "b.json"]
    artifacts.save(path, {"c.npz": b"3", "sub/d.bin": b"4"})
    assert sorted(str(p.relative_to(path)) for p in path.rglob("*") if p.is_file()) == \
        ["c.npz", "sub/d.bin"]  # a.npz and b.json are gone: replaced, not merged
    assert (path / "c.npz").read_bytes() == b"3"
    assert artifacts.load(path) == path  # folders come back as their path
    assert leftovers(tmp_path) == []


def test_write_directory_failure_keeps_old_folder(tmp_path):
    path = tmp_path / "figures"
    artifacts.write_directory(path, {"a.png": b"old", "b.png": b"old"})
    before = artifacts.content_hash(path)
    with pytest.raises(TypeError):
        artifacts.write_directory(path, {"a.png": b"new", "b.png": "not bytes"})
    assert artifacts.content_hash(path) == before
    assert (path / "a.png").read_bytes() == b"old"
    assert leftovers(tmp_path) == []


def test_write_directory_recovers_from_interrupted_write(tmp_path):
    """A write that stopped between its two renames left ``.name.old``; the next one works."""
    path = tmp_path / "models"
    old = tmp_path / ".models.old"
    old.mkdir()
    (old / "stale.bin").write_bytes(b"stale")
    artifacts.write_directory(path, {"x.bin": b"x"})  # no current folder, stale .old
    assert [p.name for p in path.iterdir()] == ["x.bin"]
    old.mkdir()
    (old / "stale.bin").write_bytes(b"stale")
    artifacts.write_directory(path, {"y.bin": b"y"})  # current folder and stale .old
    assert [p.name for p in path.iterdir()] == ["y.bin"]
    assert leftovers(tmp_path) == []


# --- save / load dispatch ----------------------------------------------------------------------


def test_save_text_and_bytes(tmp_path):
    artifacts.save(tmp_path / "index.html", "<p>é</p>")
    artifacts.save(tmp_path / "raw.bin", b"\x00\x01")
    assert (tmp_path / "index.html").read_bytes() == "<p>é</p>".encode()
    assert (tmp_path / "raw.bin").read_bytes() == b"\x00\x01"
    assert artifacts.load(tmp_path / "raw.bin") == tmp_path / "raw.bin"


def test_save_rejects_unknown_values(tmp_path):
    with pytest.raises(TypeError, match="cannot save int"):
        artifacts.save(tmp_path / "x.bin", 3)
    assert list(tmp_path.iterdir()) == []


# --- content hashes ----------------------------------------------------------------------------


def test_content_hash_of_file(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.write_bytes(b"x" * 3_000_000)  # more than one read block
    b.write_bytes(b"x" * 3_000_000)
    first = artifacts.content_hash(a)
    assert len(first) == 64
    assert artifacts.content_hash(a) == first == artifacts.content_hash(b)  # bytes, not name
    b.write_bytes(b"x" * 2_999_999 + b"y")
    assert artifacts.content_hash(b) != first


def test_content_hash_of_folder(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    artifacts.write_directory(one, {"a": b"1", "b": b"2"})
    artifacts.write_directory(two, {"b": b"2", "a": b"1"})
    digest = artifacts.content_hash(one)
    assert artifacts.content_hash(two) == digest
    artifacts.write_directory(two, {"a": b"1", "c": b"2"})
    assert artifacts.content_hash(two) != digest  # a renamed file
    artifacts.write_directory(two, {"a": b"1", "b": b"3"})
    assert artifacts.content_hash(two) != digest  # changed bytes
    artifacts.write_directory(two, {"a": b"1", "b": b"2", "sub/c": b""})
    assert artifacts.content_hash(two) != digest  # an added (empty) file


def test_content_hash_of_folder_separates_names_and_bytes(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    artifacts.write_directory(one, {"a": b"bc"})
    artifacts.write_directory(two, {"ab": b"c"})
    assert artifacts.content_hash(one) != artifacts.content_hash(two)
    artifacts.write_directory(one, {"a": b"b", "c": b""})
    artifacts.write_directory(two, {"a": b"", "bc": b""})
    assert artifacts.content_hash(one) != artifacts.content_hash(two)


def test_folder_from_finished_files_moves_them_and_removes_the_empty_scratch(tmp_path):
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    (scratch / "a.bin").write_bytes(b"streamed")
    artifacts.write_directory(tmp_path / "out", {"a.bin": scratch / "a.bin", "b.txt": b"x"})
    assert (tmp_path / "out" / "a.bin").read_bytes() == b"streamed"
    assert (tmp_path / "out" / "b.txt").read_bytes() == b"x"
    assert not scratch.exists()
