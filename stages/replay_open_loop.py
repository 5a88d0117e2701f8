"""Stage replay_open_loop: feed recorded logs to the models; compare their command with the
logged one over time — how often they agree, and where (and for how long) they do not.

Two logs: the real UCI log (24 sonars and the action the robot took), and a simulated
demonstration recorded as MCAP by replay_closed_loop (the scripted rule driving), read back
through the same ingest path as any real log.

On the real log the stored models were fitted on that very log (cut points included), so their
agreement there is in-sample (near 100 %) and says nothing. The figure that counts replays the
blocked out-of-fold predictions that validate kept (``oof_model`` names the validated model
each controller corresponds to): every sample answered by a model that saw neither it nor its
neighbours. The in-sample agreement is still reported, labelled as such.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.io.mcap_reader import ingest_scans, read_scan_table
from pipeline.io.uci import SENSOR_COLUMNS, sensor_matrix
from pipeline.params import ParamsError
from pipeline.sim.controllers import ModelController
from pipeline.stage import Stage
from pipeline.viz import figures
from stages.replay_closed_loop import controller_options, load_stored_model

MAX_LISTED = 20


@dataclass(frozen=True)
class Params:
    controllers: dict[str, dict[str, Any]] = field(default_factory=lambda: {
        "bayesnet_4": {"kind": "bayesnet", "config": "4", "oof_model": "bn_hill_climb_bic"},
        "kth_set_knn_4": {"kind": "knn", "config": "4",
                          "oof_model": "kth_set_knn_discretised"}})
    recording: str = "scripted_rule_uci_room_run0.mcap"
    window_s: float = 10.0  # rolling agreement window for the plot


def nearest_action(commands: np.ndarray, mapping: dict[str, tuple[float, float]]) -> np.ndarray:
    """The action whose (v, ω) is nearest each logged command (to compare with a model's)."""
    names = list(mapping)
    table = np.asarray([mapping[n] for n in names])
    d = np.linalg.norm(commands[:, None, :] - table[None, :, :], axis=2)
    return np.asarray(names)[np.argmin(d, axis=1)]


def disagreements(t: np.ndarray, logged: np.ndarray, predicted: np.ndarray) -> list[dict]:
    """Contiguous stretches where the model's action differs from the logged one."""
    differ = np.concatenate([[False], logged != predicted, [False]])
    starts = np.flatnonzero(~differ[:-1] & differ[1:])
    stops = np.flatnonzero(differ[:-1] & ~differ[1:])
    return [{"start_s": float(t[a]), "duration_s": float(t[b - 1] - t[a]), "samples": int(b - a),
             "logged": str(logged[a]), "predicted": str(predicted[a])}
            for a, b in zip(starts, stops, strict=True)]


def compare(t: np.ndarray, logged: np.ndarray, predicted: np.ndarray) -> dict:
    stretches = disagreements(t, logged, predicted)
    longest = sorted(stretches, key=lambda s: -s["samples"])
    return {"n": int(len(t)), "agreement": float(np.mean(logged == predicted)),
            "n_disagreement_stretches": len(stretches),
            "longest_disagreements": longest[:MAX_LISTED]}


def _sonar_frame(ranges: np.ndarray) -> pd.DataFrame:
    return pd.DataFrame(ranges.astype(np.float64), columns=list(SENSOR_COLUMNS[24]))


def run(inputs: dict, params: Params) -> dict:
    # The action -> (v, omega) mapping the recording was driven with.
    mapping = {a: tuple(c) for a, c in inputs["closed_loop"]["actions"].items()}
    readings, actions = sensor_matrix(inputs["uci_readings_24"])
    t_uci = inputs["uci_readings_24"]["t"].to_numpy()
    recording = Path(inputs["closed_loop_runs"]) / params.recording
    with tempfile.TemporaryDirectory(prefix="open_loop.") as tmp:
        ingest_scans(recording, Path(tmp) / "scans.parquet", odom_topic="/odom", progress=False)
        scalars, ranges = read_scan_table(Path(tmp) / "scans.parquet")
    sim_logged = nearest_action(scalars[["v", "omega"]].to_numpy(), mapping)
    t_sim = scalars["t"].to_numpy()
    oof = inputs["uci_validation"]["oof_predictions"]
    results: dict = {}
    series: dict = {}
    for name, spec in params.controllers.items():
        _, options = controller_options(spec, inputs)
        controller = ModelController(load_stored_model(options), features=options["features"],
                                     mapping=mapping)
        in_sample = controller.actions(readings.to_numpy())
        on_sim = controller.actions(ranges.astype(np.float64))
        out_of_fold = oof_actions(oof, spec, name, len(actions))
        results[name] = {"uci_log_out_of_fold": compare(t_uci, actions, out_of_fold),
                         "uci_log_in_sample": compare(t_uci, actions, in_sample),
                         "simulated_demonstration": compare(t_sim, sim_logged, on_sim)}
        series[name] = (t_uci, actions == out_of_fold)
    figure = figures.agreement_over_time(
        series, params.window_s,
        f"model vs logged action on the real UCI log (out of fold, {oof['protocol']})")
    return {"open_loop": {"results": results, "recording": params.recording,
                          "out_of_fold_protocol": oof["protocol"],
                          "logs": {"uci_log_out_of_fold": "real UCI log, out-of-fold predictions",
                                   "uci_log_in_sample": "real UCI log, IN-SAMPLE (the stored "
                                   "model was fitted on this log)",
                                   "simulated_demonstration": "simulated demonstration"}},
            "open_loop_figures": {"agreement_uci.png": figure}}


def oof_actions(oof: dict, spec: dict, name: str, n: int) -> np.ndarray:
    """The validated model's out-of-fold predictions on the real log for one controller."""
    config, model = str(spec.get("config", "4")), spec.get("oof_model")
    if model is None:
        raise ParamsError(f"replay_open_loop.controllers.{name}: needs 'oof_model', the "
                          f"[validate.models] entry it corresponds to")
    found = oof["predictions"].get(config, {}).get(model)
    if found is None:
        raise ParamsError(f"replay_open_loop.controllers.{name}: validate kept no "
                          f"out-of-fold predictions for {model!r} on {config} sensors")
    if len(found) != n:
        raise ValueError(f"out-of-fold predictions of {model!r} ({config} sensors) have "
                         f"{len(found)} rows, the real log {n}")
    return np.asarray(found, dtype=str)


STAGE = Stage(
    name="replay_open_loop",
    run=run,
    inputs=("uci_readings_24", "bayesnet_models", "knn_models", "closed_loop",
            "closed_loop_runs", "uci_validation"),
    outputs=("open_loop", "open_loop_figures"),
    params_type=Params,
    description="models replayed on recorded logs: agreement with the logged commands",
)
