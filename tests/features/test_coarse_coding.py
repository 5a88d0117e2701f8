"""Coarse coding of the sonar ring, checked against the published simplified-distance files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.pipeline import Pipeline
from sklearn.tree import DecisionTreeClassifier

from pipeline.features.coarse_coding import UCI_ARCS, ArcCoarseCoder, arc_minima, validate_arcs
from pipeline.io.uci import SENSOR_COLUMNS, format_uci, read_uci, sensor_matrix

LOGS = Path(__file__).resolve().parents[2] / "logs" / "uci"


@pytest.fixture(scope="module")
def logs() -> dict:
    """n -> (readings matrix, actions) of the published n-sensor file."""
    out = {}
    for n in (24, 4, 2):
        X, actions = sensor_matrix(read_uci(LOGS / f"sensor_readings_{n}.data", n).table)
        out[n] = (X.to_numpy(), actions)
    return out


def mismatched_rows(coarse: np.ndarray, published: np.ndarray) -> int:
    """Rows where any coarse-coded value differs (exactly) from the published one."""
    assert coarse.shape == published.shape
    return int((coarse != published).any(axis=1).sum())


def test_uci_arcs_are_named_and_ordered_like_the_published_columns():
    assert tuple(UCI_ARCS) == SENSOR_COLUMNS[4]
    assert tuple(UCI_ARCS)[:2] == SENSOR_COLUMNS[2]


def test_default_arcs_reproduce_the_4_sensor_file_row_for_row(logs):
    X24, actions24 = logs[24]
    X4, actions4 = logs[4]
    np.testing.assert_array_equal(actions24, actions4)  # the rows are the same samples
    coarse = arc_minima(X24, UCI_ARCS)
    assert coarse.shape == X4.shape == (5456, 4)
    assert mismatched_rows(coarse, X4) == 0


def test_default_arcs_reproduce_the_published_4_sensor_bytes(logs):
    X24, actions = logs[24]
    text = format_uci(arc_minima(X24, UCI_ARCS), actions, line_ending="\r\n", final_newline=False)
    assert text.encode() == (LOGS / "sensor_readings_4.data").read_bytes()


def test_front_and_left_arcs_reproduce_the_2_sensor_file(logs):
    X24, _ = logs[24]
    X2, _ = logs[2]
    coarse = arc_minima(X24, UCI_ARCS)[:, :2]
    assert mismatched_rows(coarse, X2) == 0
    two = arc_minima(X24, {name: UCI_ARCS[name] for name in SENSOR_COLUMNS[2]})
    np.testing.assert_array_equal(two, coarse)


def _perturbations():
    """Each arc widened or narrowed by one sensor at either end (ring order, 24 -> 1)."""
    for name, sensors in UCI_ARCS.items():
        yield name, "drop first", sensors[1:]
        yield name, "drop last", sensors[:-1]
        yield name, "add before", [sensors[0] - 1, *sensors]
        yield name, "add after", [*sensors, sensors[-1] % 24 + 1]


@pytest.mark.parametrize("name, change, sensors", list(_perturbations()))
def test_a_different_arc_does_not_reproduce_the_published_column(logs, name, change, sensors):
    X24, _ = logs[24]
    X4, _ = logs[4]
    arcs = {**UCI_ARCS, name: sensors}
    coarse = arc_minima(X24, arcs)
    j = list(UCI_ARCS).index(name)
    assert mismatched_rows(coarse[:, [j]], X4[:, [j]]) > 0
    others = [k for k in range(4) if k != j]
    assert mismatched_rows(coarse[:, others], X4[:, others]) == 0  # only that column changed


def test_arc_minima_values_on_a_small_example():
    readings = np.array([[3.0, 1.0, 2.0, 5.0], [0.5, 4.0, 4.0, 0.25]])
    out = arc_minima(readings, {"a": [1, 2], "b": [3], "c": [4, 1]})
    np.testing.assert_array_equal(out, [[1.0, 2.0, 3.0], [0.5, 4.0, 0.25]])


def test_arc_minima_rejects_one_dimensional_readings():
    with pytest.raises(ValueError, match=r"2-D .* shape \(24,\)"):
        arc_minima(np.ones(24), UCI_ARCS)


# --- validate_arcs ------------------------------------------------------------------------------


def test_validate_arcs_accepts_the_defaults():
    assert validate_arcs(UCI_ARCS, 24) is None
    assert validate_arcs({"x": (np.int64(1), 24)}, 24) is None


@pytest.mark.parametrize(
    "sensors, shown",
    [([0, 3], "[0]"), ([24, 25], "[25]"), ([-1], "[-1]"), ([2.5], "[2.5]"), (["3"], "['3']"),
     ([True], "[True]")],
)
def test_validate_arcs_names_the_arc_and_the_bad_sensors(sensors, shown):
    arcs = {**UCI_ARCS, "SD_left": sensors}
    with pytest.raises(ValueError) as info:
        validate_arcs(arcs, 24)
    message = str(info.value)
    assert "'SD_left'" in message and shown in message and "1..24" in message
    assert "SD_front" not in message


def test_validate_arcs_empty_arc_and_no_arcs():
    with pytest.raises(ValueError, match="arc 'SD_back' has no sensors"):
        validate_arcs({"SD_front": [13], "SD_back": []}, 24)
    with pytest.raises(ValueError, match="no arcs given"):
        validate_arcs({}, 24)


def test_validate_arcs_checks_against_the_sensor_count():
    with pytest.raises(ValueError, match=r"arc 'SD_front' names sensors \[11, 12, 13, 14, 15\]"):
        validate_arcs(UCI_ARCS, 4)


# --- ArcCoarseCoder -----------------------------------------------------------------------------


def test_coder_in_a_pipeline_learns_the_exact_rule(logs):
    """The class is an exact 4-leaf rule on SD_front and SD_left (logs/uci/README.md); after
    coarse coding, a 4-leaf tree finds it from the raw 24 readings."""
    X24, y = logs[24]
    X4, _ = logs[4]
    model = Pipeline([
        ("coarse", ArcCoarseCoder({k: UCI_ARCS[k] for k in ("SD_front", "SD_left")})),
        ("tree", DecisionTreeClassifier(max_leaf_nodes=4, random_state=0)),
    ])
    model.fit(X24, y)
    assert model.score(X24, y) == 1.0
    np.testing.assert_array_equal(model.named_steps["coarse"].transform(X24), X4[:, :2])
    # without the coder, the same tree on the raw readings cannot express the rule
    raw = DecisionTreeClassifier(max_leaf_nodes=4, random_state=0).fit(X24, y)
    assert raw.score(X24, y) < 0.95


def test_coder_defaults_clone_and_feature_names(logs):
    X24, _ = logs[24]
    X4, _ = logs[4]
    coder = ArcCoarseCoder()
    assert coder.get_params() == {"arcs": None}
    frame = pd.DataFrame(X24, columns=SENSOR_COLUMNS[24])
    fitted = clone(coder).set_output(transform="pandas").fit(frame)
    out = fitted.transform(frame)
    assert list(out.columns) == list(SENSOR_COLUMNS[4])
    np.testing.assert_array_equal(out.to_numpy(), X4)
    assert list(fitted.get_feature_names_out()) == list(SENSOR_COLUMNS[4])
    assert coder.get_params()["arcs"] is None and not hasattr(coder, "arcs_")  # clone, not coder


def test_coder_rejects_a_wrong_column_count(logs):
    X24, _ = logs[24]
    coder = ArcCoarseCoder().fit(X24)
    with pytest.raises(ValueError, match="expected 24 sensor columns, got 23"):
        coder.transform(X24[:, :23])
    with pytest.raises(ValueError, match="2-D"):
        coder.transform(X24[0])


def test_coder_rejects_arcs_beyond_the_fitted_columns(logs):
    X4, _ = logs[4]
    with pytest.raises(ValueError, match=r"arc 'SD_front' names sensors .* 1\.\.4"):
        ArcCoarseCoder().fit(X4)


def test_coder_must_be_fitted_first(logs):
    with pytest.raises(NotFittedError):
        ArcCoarseCoder().transform(logs[24][0])
