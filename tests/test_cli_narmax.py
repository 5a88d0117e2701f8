"""python -m pipeline narmax: terms with ERR, JSON model, and named bad-input errors."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main


@pytest.fixture()
def table(tmp_path):
    rng = np.random.default_rng(0)
    df = pd.DataFrame(rng.uniform(0, 1.5, (300, 3)), columns=["u4", "u5", "u8"])
    df["c"] = rng.integers(1, 3, 300)
    df["w"] = 0.183 - 0.187 * df.u4 + 0.265 * df.u8 + 0.1 * df.c * df.u5
    path = tmp_path / "t.parquet"
    df.to_parquet(path)
    df.assign(flat=1.0).to_csv(tmp_path / "t.csv", index=False)
    return path


def test_prints_terms_and_json(table, capsys):
    assert main(["narmax", str(table), "--output", "w", "--inputs", "u4,u5,u8,c",
                 "--degree", "2", "--n-terms", "4", "--prune", "--json"]) == 0
    model = json.loads(capsys.readouterr().out)
    assert model["output"] == "w"
    terms = {tuple(map(tuple, t["factors"])): t["coefficient"] for t in model["terms"]}
    assert terms[(("u5", 0, 1), ("c", 0, 1))] == pytest.approx(0.1, abs=1e-8)
    assert terms[()] == pytest.approx(0.183, abs=1e-8)
    assert sum(t["err"] for t in model["terms"]) == pytest.approx(1.0, abs=1e-8)
    assert model["dropped_dependent"] == ["c(n)²"]
    assert main(["narmax", str(table), "--output", "w", "--inputs", "u4,u8",
                 "--criterion", "bic"]) == 0
    assert "ERR (%)" in capsys.readouterr().out


@pytest.mark.parametrize("inputs, message", [
    ("u4,nope", "no column 'nope'"), ("u4,flat", "column 'flat' is constant")])
def test_bad_input_exits_4_naming_file_and_column(table, caplog, inputs, message):
    csv = str(table.with_suffix(".csv"))
    assert main(["narmax", csv, "--output", "w", "--inputs", inputs]) == 4
    assert message in caplog.text and csv in caplog.text


def test_nan_and_too_few_rows(tmp_path, caplog):
    df = pd.DataFrame({"a": [0.1, np.nan, 0.3, 0.5, 0.2, 0.9], "y": [1.0, 2, 3, 4, 5, 7]})
    df.to_csv(tmp_path / "nan.csv", index=False)
    assert main(["narmax", str(tmp_path / "nan.csv"), "--output", "y", "--inputs", "a"]) == 4
    assert "'a' has NaN/inf at row 1" in caplog.text
    df.fillna(0.4).to_csv(tmp_path / "few.csv", index=False)
    assert main(["narmax", str(tmp_path / "few.csv"), "--output", "y", "--inputs", "a",
                 "--degree", "2", "--input-lags", "2"]) == 4
    assert "too few" in caplog.text


def test_iofr_flag_refines_and_is_exclusive_with_prune(table, capsys):
    args = ["narmax", str(table), "--output", "w", "--inputs", "u4,u5,u8,c", "--degree", "2",
            "--n-terms", "4", "--json"]
    assert main([*args, "--iofr"]) == 0
    model = json.loads(capsys.readouterr().out)
    assert len(model["terms"]) == 4
    # The iterative OFR is a local search from the greedy model: here (the constant never
    # chosen early) it keeps the greedy model's residual, which prune's superset avoids.
    assert sum(t["err"] for t in model["terms"]) < 1.0 - 1e-6
    with pytest.raises(SystemExit):
        main([*args, "--iofr", "--prune"])
