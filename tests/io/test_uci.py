"""read_uci / format_uci on the real published UCI logs and on corrupted copies of them."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.io.uci import (
    ACTIONS,
    SENSOR_COLUMNS,
    UciFormatError,
    format_uci,
    read_uci,
    sensor_matrix,
)

ROOT = Path(__file__).resolve().parents[2]
LOGS = ROOT / "logs" / "uci"
N_SAMPLES = 5456
CLASS_COUNTS = {
    "Move-Forward": 2205,
    "Sharp-Right-Turn": 2097,
    "Slight-Right-Turn": 826,
    "Slight-Left-Turn": 328,
}
#: Each published file's line-ending convention: (line ending, newline after the last row).
CONVENTIONS = {24: ("\n", True), 4: ("\r\n", False), 2: ("\n", False)}


def log_path(n: int) -> Path:
    return LOGS / f"sensor_readings_{n}.data"


@pytest.fixture(scope="module")
def published() -> dict:
    return {n: read_uci(log_path(n), n_sensors=n) for n in SENSOR_COLUMNS}


def data_lines(n: int) -> list[bytes]:
    """The rows of a published file as bytes, without line ends."""
    return log_path(n).read_bytes().replace(b"\r\n", b"\n").rstrip(b"\n").split(b"\n")


def at(path: Path, line: int | None = None) -> str:
    """Regex for the start of an error message: the file, and the line if given."""
    return "^" + re.escape(f"{path}:{line}: " if line is not None else f"{path}: ")


def write_lines(path: Path, lines: list[bytes], eol: bytes = b"\n", final: bool = True) -> Path:
    path.write_bytes(eol.join(lines) + (eol if final else b""))
    return path


# --- the real files ------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [24, 4, 2])
def test_published_file_parses_to_the_canonical_table(published, n):
    result = published[n]
    table = result.table
    assert result.n_sensors == n
    assert result.had_header is False
    assert result.skipped == []
    assert result.path == log_path(n)
    assert list(table.columns) == ["sample", "t", *SENSOR_COLUMNS[n], "action"]
    assert len(table) == N_SAMPLES
    assert table["sample"].dtype == np.int64
    np.testing.assert_array_equal(table["sample"].to_numpy(), np.arange(N_SAMPLES))
    assert table["t"].dtype == np.float64
    np.testing.assert_array_equal(table["t"].to_numpy(), np.arange(N_SAMPLES) / 9.0)
    readings = table[list(SENSOR_COLUMNS[n])]
    assert (readings.dtypes == np.float64).all()
    assert np.isfinite(readings.to_numpy()).all() and (readings.to_numpy() >= 0).all()
    assert isinstance(table["action"].dtype, pd.CategoricalDtype)
    assert list(table["action"].cat.categories) == list(ACTIONS)
    assert table["action"].value_counts().to_dict() == CLASS_COUNTS


def test_published_files_agree_on_every_label(published):
    labels = [published[n].table["action"].to_numpy(dtype=str) for n in (24, 4, 2)]
    np.testing.assert_array_equal(labels[0], labels[1])
    np.testing.assert_array_equal(labels[0], labels[2])


def test_first_row_values(published):
    """Spot check against the bytes of line 1 (a parser that shifts columns fails here)."""
    row = published[24].table.iloc[0]
    assert row["S1"] == 0.438 and row["S2"] == 0.498 and row["S24"] == 0.429
    assert row["action"] == "Slight-Right-Turn"
    assert published[4].table.iloc[-1][["SD_front", "SD_back"]].tolist() == [0.854, 1.168]


# --- the same content in every accepted encoding ------------------------------------------------


@pytest.mark.parametrize(
    "n, header, eol, final, trailing_blank",
    list(itertools.product([24, 4, 2], [False, True], [b"\n", b"\r\n"], [True, False], [0, 3])),
)
def test_encodings_of_the_same_content_parse_identically(
    published, tmp_path, n, header, eol, final, trailing_blank
):
    lines = data_lines(n)
    if header:
        lines = [",".join([*SENSOR_COLUMNS[n], "Class"]).encode(), *lines]
    body = eol.join(lines) + (eol if final else b"")
    body += (b"  " + eol) * trailing_blank  # blank (or whitespace-only) lines after the data
    path = tmp_path / "copy.data"
    path.write_bytes(body)

    result = read_uci(path)
    assert result.had_header is header
    assert result.n_sensors == n
    assert result.skipped == []
    pd.testing.assert_frame_equal(result.table, published[n].table)


def test_utf8_byte_order_mark_is_not_taken_for_a_header(published, tmp_path):
    path = tmp_path / "bom.data"
    path.write_bytes(b"\xef\xbb\xbf" + log_path(2).read_bytes())
    result = read_uci(path)
    assert result.had_header is False
    pd.testing.assert_frame_equal(result.table, published[2].table)


# --- malformations: the file, the line and what is wrong -----------------------------------------

LINE = 1234  # 1-based line number of the corrupted row


def _set_field(index: int, value: bytes):
    def corrupt(line: bytes) -> bytes:
        fields = line.split(b",")
        fields[index] = value
        return b",".join(fields)

    return corrupt


MALFORMATIONS = {
    "too few fields": (lambda line: line.rsplit(b",", 2)[0] + b"," + line.rsplit(b",", 1)[1],
                       "expected 25 fields (24 readings + action), got 24"),
    "too many fields": (lambda line: line + b",0.5", "expected 25 fields (24 readings + action), "
                        "got 26"),
    "non-numeric": (_set_field(2, b"0.5x1"), "field 3 is not a number: '0.5x1'"),
    "negative": (_set_field(4, b"-0.512"), "field 5 is a negative distance: -0.512"),
    "NaN": (_set_field(1, b"NaN"), "field 2 is not a finite reading: 'NaN'"),
    "inf": (_set_field(23, b"inf"), "field 24 is not a finite reading: 'inf'"),
    "unknown class": (_set_field(24, b"Turn-Around"), "unknown action 'Turn-Around'"),
    "non-UTF-8": (lambda line: line[:3] + b"\xff" + line[4:], "not UTF-8 text: byte 0xff at "
                  "column 4"),
    "blank line": (lambda line: b"", "blank line inside the data"),
}


@pytest.mark.parametrize("kind", MALFORMATIONS)
@pytest.mark.parametrize("inferred", [False, True], ids=["n_sensors=24", "inferred"])
def test_malformed_row_names_file_line_and_problem(tmp_path, kind, inferred):
    corrupt, expected = MALFORMATIONS[kind]
    lines = data_lines(24)
    lines[LINE - 1] = corrupt(lines[LINE - 1])
    path = write_lines(tmp_path / "bad.data", lines)
    with pytest.raises(UciFormatError) as info:
        read_uci(path, n_sensors=None if inferred else 24)
    message = str(info.value)
    assert message.startswith(f"{path}:{LINE}: "), message
    assert expected in message


@pytest.mark.parametrize("n", [4, 2])
def test_line_numbers_are_exact_in_the_other_files(tmp_path, n):
    """Same check on the 4-sensor (CRLF) and 2-sensor copies, written with their conventions."""
    eol, final = CONVENTIONS[n]
    lines = data_lines(n)
    lines[LINE - 1] = lines[LINE - 1].replace(b"-", b"_", 1)  # e.g. Move_Forward
    path = write_lines(tmp_path / "bad.data", lines, eol.encode(), final)
    with pytest.raises(UciFormatError, match=at(path, LINE) + r"unknown action "):
        read_uci(path, n_sensors=n)


def test_corrupted_first_row_is_an_error_not_a_header(tmp_path):
    lines = data_lines(24)
    lines[0] = b"x" + lines[0]
    path = write_lines(tmp_path / "bad.data", lines)
    with pytest.raises(UciFormatError, match=at(path, 1) + r"field 1 is not a number: 'x0.438'"):
        read_uci(path)


def test_line_numbers_count_the_header(tmp_path):
    lines = [b"a,b,class", *data_lines(2)]
    lines[LINE - 1] = _set_field(0, b"-1")(lines[LINE - 1])
    path = write_lines(tmp_path / "bad.data", lines)
    with pytest.raises(UciFormatError, match=at(path, LINE) + r"field 1 is a negative distance"):
        read_uci(path)


@pytest.mark.parametrize("content", [b"", b"\n", b"\r\n\r\n  \n"], ids=["empty", "LF", "blanks"])
def test_empty_file(tmp_path, content):
    path = tmp_path / "empty.data"
    path.write_bytes(content)
    with pytest.raises(UciFormatError, match=at(path) + r"empty file, no data rows"):
        read_uci(path)


def test_header_only(tmp_path):
    path = write_lines(tmp_path / "header.data", [b"SD_front,SD_left,Class"])
    with pytest.raises(UciFormatError, match=at(path) + r"no data rows after the header"):
        read_uci(path)


def test_wrong_sensor_count_for_the_file():
    path = log_path(4)
    with pytest.raises(UciFormatError, match=at(path, 1) + r"expected 25 fields .* got 5"):
        read_uci(path, n_sensors=24)


def test_unsupported_field_count(tmp_path):
    path = write_lines(tmp_path / "six.data", [b"1,2,3,4,5,Move-Forward"])
    with pytest.raises(UciFormatError, match=at(path, 1) + r"6 fields; a UCI log has 25, 5 or 3"):
        read_uci(path)


def test_unsupported_n_sensors_argument():
    with pytest.raises(ValueError, match="n_sensors must be one of"):
        read_uci(log_path(2), n_sensors=3)


# --- skip_bad_rows ------------------------------------------------------------------------------


@pytest.mark.parametrize("header", [False, True])
def test_skip_bad_rows_drops_exactly_the_bad_rows(published, tmp_path, header):
    lines = data_lines(24)
    bad = {1: MALFORMATIONS["non-numeric"], LINE: MALFORMATIONS["NaN"],
           3000: MALFORMATIONS["blank line"], 4000: MALFORMATIONS["non-UTF-8"],
           N_SAMPLES: MALFORMATIONS["unknown class"]}
    for number, (corrupt, _) in bad.items():
        lines[number - 1] = corrupt(lines[number - 1])
    offset = 1 if header else 0
    if header:
        lines.insert(0, ",".join([*SENSOR_COLUMNS[24], "Class"]).encode())
    path = write_lines(tmp_path / "bad.data", lines)

    result = read_uci(path, n_sensors=24, skip_bad_rows=True)

    assert result.had_header is header
    assert len(result.skipped) == len(bad)
    for message, (number, (_, expected)) in zip(result.skipped, sorted(bad.items()), strict=True):
        assert message.startswith(f"{path}:{number + offset}: ")
        assert expected in message
    good = np.setdiff1d(np.arange(N_SAMPLES), np.asarray(sorted(bad)) - 1)
    table = result.table
    assert len(table) == N_SAMPLES - len(bad)
    np.testing.assert_array_equal(table["sample"].to_numpy(), good)  # gaps where bad rows were
    np.testing.assert_array_equal(table["t"].to_numpy(), good / 9.0)
    expected_table = published[24].table.iloc[good].reset_index(drop=True)
    pd.testing.assert_frame_equal(table, expected_table)


def test_skip_bad_rows_when_every_row_is_bad(tmp_path):
    path = write_lines(tmp_path / "bad.data", [b"1,2,Fly", b"1,-2,Move-Forward"])
    with pytest.raises(UciFormatError, match=at(path) + r"no valid data rows \(2 bad rows skipped"):
        read_uci(path, n_sensors=2, skip_bad_rows=True)


# --- format_uci ---------------------------------------------------------------------------------


def test_published_line_ending_conventions():
    """What the README says about each file, checked on the bytes."""
    raw = {n: log_path(n).read_bytes() for n in (24, 4, 2)}
    assert raw[24].count(b"\n") == N_SAMPLES and b"\r" not in raw[24] and raw[24].endswith(b"\n")
    assert raw[4].count(b"\r\n") == raw[4].count(b"\n") == N_SAMPLES - 1
    assert not raw[4].endswith(b"\n")
    assert raw[2].count(b"\n") == N_SAMPLES - 1 and b"\r" not in raw[2]
    assert not raw[2].endswith(b"\n")


@pytest.mark.parametrize("n", [24, 4, 2])
def test_format_uci_reproduces_the_published_bytes(published, n):
    eol, final = CONVENTIONS[n]
    X, actions = sensor_matrix(published[n].table)
    text = format_uci(X.to_numpy(), actions, line_ending=eol, final_newline=final)
    assert text.encode("utf-8") == log_path(n).read_bytes()


def test_format_uci_then_read_uci_round_trips(published, tmp_path):
    X, actions = sensor_matrix(published[4].table)
    path = tmp_path / "out.data"
    path.write_text(format_uci(X.to_numpy(), actions), encoding="utf-8", newline="")
    assert path.read_bytes().endswith(b"Sharp-Right-Turn\n") and b"\r" not in path.read_bytes()
    pd.testing.assert_frame_equal(read_uci(path).table, published[4].table)


def test_format_uci_rejects_mismatched_lengths():
    with pytest.raises(ValueError):
        format_uci(np.zeros((3, 2)), ["Move-Forward"] * 2)
