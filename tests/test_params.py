"""Tests for pipeline.params: typed stage parameters read from params.toml, typos rejected."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pytest

from pipeline.graph import Graph
from pipeline.params import ParamsError, as_plain, build, close_match_hint, read_toml

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "params.toml"


def graph_with(tmp_path: Path, old: str, new: str) -> Graph:
    """A graph over the repo's params.toml with one piece of text replaced."""
    text = PARAMS.read_text()
    assert text.count(old) == 1, old
    path = tmp_path / "params.toml"
    path.write_text(text.replace(old, new))
    return Graph(path, root=tmp_path)


def error(tmp_path: Path, old: str, new: str) -> str:
    with pytest.raises(ParamsError) as info:
        graph_with(tmp_path, old, new)
    return str(info.value)


# --- the real file -----------------------------------------------------------------------------


def test_real_params_load_typed():
    graph = Graph(PARAMS)
    assert graph.params["ingest_uci"].skip_bad_rows is False
    discretise = graph.params["discretise"]
    assert (discretise.method, discretise.max_bins) == ("mdl", 8)
    assert graph.params["coarse_code"].arcs["SD_front"] == (11, 12, 13, 14, 15)
    fit = graph.params["fit_bayesnet"]
    assert fit.variants == ("hill_climb", "naive_bayes", "tan")
    assert isinstance(fit.equivalent_sample_size, float)
    validate = graph.params["validate"]
    assert (validate.seed, validate.blocked_gap, validate.n_jobs) == (0, 9, 2)
    assert {"bn_tan", "kth_set_knn", "majority"} <= set(validate.models)
    # Model specs come back with every default filled in.
    assert validate.models["bn_tan"]["discretiser"] == "mdl"
    assert tuple(validate.models["bn_tan"]["configs"]) == ("24", "4", "2")
    assert tuple(validate.models["bn_hill_climb_no_back"]["configs"]) == ("24", "4")
    assert graph.params["fit_knn"].model["kind"] == "kth_set_knn"
    assert graph.params["report"].title.startswith("Robot behaviour models")


def test_params_are_frozen():
    params = Graph(PARAMS).params["discretise"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.max_bins = 3


def test_int_accepted_where_float_declared(tmp_path):
    graph = graph_with(tmp_path, "equivalent_sample_size = 10.0", "equivalent_sample_size = 4")
    value = graph.params["fit_bayesnet"].equivalent_sample_size
    assert value == 4.0 and isinstance(value, float)


# --- unknown sections and keys -----------------------------------------------------------------


def test_unknown_section_has_hint(tmp_path):
    message = error(tmp_path, "[discretise]", "[discretize]")
    assert "unknown key 'discretize'" in message
    assert "did you mean 'discretise'" in message
    assert str(tmp_path / "params.toml") in message


def test_unknown_key_has_hint(tmp_path):
    message = error(tmp_path, "seed = 0\nprotocols", "sed = 0\nprotocols")
    assert "[validate]" in message
    assert "unknown key 'sed'" in message
    assert "did you mean 'seed'" in message


def test_unknown_key_without_close_match_lists_known_keys(tmp_path):
    message = error(tmp_path, "max_bins = 8", "max_bins = 8\nzzz = 1")
    assert "unknown key 'zzz'" in message
    assert "did you mean" not in message
    assert "known keys: max_bins, method, n_bins, thresholds" in message


def test_nested_table_key_typo(tmp_path):
    message = error(tmp_path, "SD_back = [23, 24]", "SD_back = [23, 24]\n[coarse_code.arks]")
    assert "unknown key 'arks'" in message and "did you mean 'arcs'" in message


# --- wrong types -------------------------------------------------------------------------------


@pytest.mark.parametrize(("old", "new", "where", "expected"), [
    ("max_bins = 8", 'max_bins = "8"', "[discretise].max_bins", "expected an integer"),
    ("max_bins = 8", "max_bins = true", "[discretise].max_bins", "expected an integer"),
    ("max_bins = 8", "max_bins = 8.0", "[discretise].max_bins", "expected an integer"),
    ("seed = 0\nprotocols", "seed = false\nprotocols", "[validate].seed", "expected an integer"),
    ("skip_bad_rows = false", "skip_bad_rows = 0", "[ingest_uci].skip_bad_rows", "expected bool"),
    ("equivalent_sample_size = 10.0", 'equivalent_sample_size = "10"',
     "[fit_bayesnet].equivalent_sample_size", "expected a number"),
    ("equivalent_sample_size = 10.0", "equivalent_sample_size = true",
     "[fit_bayesnet].equivalent_sample_size", "expected a number"),
    ('variants = ["hill_climb", "naive_bayes", "tan"]', 'variants = "tan"',
     "[fit_bayesnet].variants", "expected a list"),
    ('variants = ["hill_climb", "naive_bayes", "tan"]', 'variants = ["tan", 3]',
     "[fit_bayesnet].variants[1]", "expected str"),
    ("SD_back = [23, 24]", 'SD_back = [23, "24"]', "[coarse_code].arcs.SD_back[1]",
     "expected an integer"),
    ('[report]\ntitle = "', '[report]\ntitle = 3  # "', "[report].title", "expected str"),
])
def test_wrong_type_names_the_key(tmp_path, old, new, where, expected):
    message = error(tmp_path, old, new)
    assert where in message
    assert expected in message


@pytest.mark.parametrize(("old", "new", "expected"), [
    ('method = "mdl"', 'method = "mdll"', "method must be one of"),
    ("SD_back = [23, 24]", "SD_back = [23, 25]", "arc 'SD_back' names sensors [25]"),
    ('protocols = ["static"', 'protocols = ["statik"', "unknown protocols ['statik']"),
    ('variants = ["hill_climb", "naive_bayes", "tan"]', 'variants = ["hill-climb"]',
     "variants ['hill-climb']"),
])
def test_invalid_values_rejected_by_the_stage(tmp_path, old, new, expected):
    message = error(tmp_path, old, new)
    assert expected in message
    assert str(tmp_path / "params.toml") in message


# --- model specs -------------------------------------------------------------------------------


def test_model_spec_typo_has_hint(tmp_path):
    message = error(tmp_path, 'features = "coarse"\nstructure = "tan"',
                    'features = "coarse"\nstrucure = "tan"')
    assert "bn_tan" in message
    assert "unknown key 'strucure'" in message
    assert "did you mean 'structure'" in message


def test_model_option_of_another_kind_rejected(tmp_path):
    # n_neighbors belongs to "knn", not to "majority".
    message = error(tmp_path, '[validate.models.majority]\nkind = "majority"',
                    '[validate.models.majority]\nkind = "majority"\nn_neighbors = 3')
    assert "majority" in message and "unknown key 'n_neighbors'" in message


def test_unknown_model_kind_rejected(tmp_path):
    message = error(tmp_path, '[validate.models.decision_tree]\nkind = "decision_tree"',
                    '[validate.models.decision_tree]\nkind = "decision_forest"')
    assert "decision_tree" in message  # the model's name, and the kinds it could be
    assert "kind must be one of" in message
    assert "'decision_forest'" in message


def test_model_without_kind_rejected(tmp_path):
    message = error(tmp_path, '[validate.models.majority]\nkind = "majority"\n',
                    "[validate.models.majority]\n")
    assert "models.majority: kind must be one of" in message


def test_fit_knn_model_typo_and_kind(tmp_path):
    message = error(tmp_path, "[fit_knn.model]\nkind = \"kth_set_knn\"\nn_sets = 1",
                    "[fit_knn.model]\nkind = \"kth_set_knn\"\nn_set = 1")
    assert "did you mean 'n_sets'" in message
    from stages import fit_knn

    with pytest.raises(ParamsError, match="must be 'kth_set_knn', got 'knn'"):
        build(fit_knn.Params, {"model": {"kind": "knn", "n_neighbors": 3}}, "t")
    # Defaults are filled into the spec the stage (and the params hash) sees.
    assert build(fit_knn.Params, {}, "t").model["n_sets"] == 1


def test_no_models_rejected():
    from stages import validate

    with pytest.raises(ParamsError, match="t: no models to validate"):
        build(validate.Params, {"seed": 1}, "t")


# --- the file itself ---------------------------------------------------------------------------


def test_missing_file(tmp_path):
    with pytest.raises(ParamsError, match="params file not found"):
        Graph(tmp_path / "nope.toml", root=tmp_path)


def test_malformed_toml_names_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[discretise\nmax_bins = 8\n")
    with pytest.raises(ParamsError, match="bad.toml"):
        read_toml(path)


def test_artifacts_must_be_a_table(tmp_path):
    path = tmp_path / "params.toml"
    path.write_text('artifacts = "build"\n')
    with pytest.raises(ParamsError, match=r"\[artifacts\] must be a table"):
        Graph(path, root=tmp_path)


# --- build() on its own ------------------------------------------------------------------------


@dataclass(frozen=True)
class Inner:
    depth: int = 1


@dataclass(frozen=True)
class Example:
    name: str
    mode: Literal["fast", "slow"] = "fast"
    limit: int | None = None
    weights: tuple[float, ...] = ()
    inner: Inner = field(default_factory=Inner)

    def __post_init__(self) -> None:
        if self.limit is not None and self.limit < 0:
            raise ValueError("limit must be >= 0")


def test_build_converts_and_checks():
    params = build(Example, {"name": "x", "mode": "slow", "limit": 3, "weights": [1, 2.5],
                             "inner": {"depth": 4}}, "t")
    assert params == Example("x", "slow", 3, (1.0, 2.5), Inner(4))
    assert isinstance(params.weights[0], float)
    assert build(Example, {"name": "y"}, "t") == Example("y")
    assert as_plain(params) == {"name": "x", "mode": "slow", "limit": 3, "weights": [1.0, 2.5],
                                "inner": {"depth": 4}}


@pytest.mark.parametrize(("data", "expected"), [
    ({"name": "x", "mode": "medium"}, "t.mode: 'medium' is not one of 'fast', 'slow'"),
    ({"name": "x", "limit": "3"}, "t.limit: '3' does not fit"),
    ({"name": "x", "inner": 3}, "t.inner: expected a table"),
    ({"name": "x", "inner": {"dpth": 2}}, "did you mean 'depth'"),
    ({"name": "x", "limit": -1}, "t: limit must be >= 0"),
    ({}, "t: "),  # a required field missing
    ("name = x", "t: expected a table"),
])
def test_build_errors(data, expected):
    with pytest.raises(ParamsError) as info:
        build(Example, data, "t")
    assert expected in str(info.value)


def test_close_match_hint():
    assert close_match_hint("discretize", ["discretise", "validate"]) == \
        " (did you mean 'discretise'?)"
    assert close_match_hint("zzz", ["discretise"]) == ""
