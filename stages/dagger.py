"""Stage dagger: fix the learned controllers' covariate shift by aggregating the demonstrator's
labels in simulation (DAgger), in training rooms only.

Iteration i drives the current model (fitted on the real UCI log plus every state labelled so
far) in the training rooms (``uci_room`` and generated rooms with seeds below the held-out
ones), labels every ``readings_every``-th visited state with the UCI rule read from the
simulated sonar ring, adds them to the training set and refits. Each iteration's closed-loop
verdict in the training rooms (the same criterion as everywhere), its disagreement with the
demonstrator on its own states and the training set's size are logged. The real-log-only model
(iteration 0) stays the faithful reproduction; replay_closed_loop drives the final DAgger
model beside it, in uci_room and the held-out rooms.

Stored without pickle: per model an ``.npz`` of the aggregated training set (features, labels)
and ``dagger.json`` with the model spec and the log; refitting the spec on the set gives the
model back exactly (the estimators are deterministic given their seed).
"""

from __future__ import annotations

import dataclasses
import io
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.evaluation.replay import ReplayJob, replay
from pipeline.io.artifacts import to_json
from pipeline.io.uci import sensor_matrix
from pipeline.params import ParamsError, check_full_sizes
from pipeline.sim.controllers import ACTION_COMMANDS
from pipeline.sim.dagger import FEATURE_COUNTS, aggregate, demonstrator_labels
from pipeline.sim.rooms import SET_PREFIX, is_room_name, room_set_seeds
from pipeline.stage import Stage

log = logging.getLogger("pipeline")


def _default_models() -> dict[str, dict[str, Any]]:
    return {"bayesnet_4": {"kind": "bayesnet", "structure": "hill_climb", "score": "bic",
                           "discretiser": "mdl", "config": "4"}}


@dataclass(frozen=True)
class Params:
    seed: int = 0
    iterations: int = 3
    training_rooms: list[str] = field(default_factory=lambda: ["uci_room", "rooms:1000:4"])
    runs_per_room: int = 5  # robots per shipped scenario; per room of a set: start poses
    n_steps: int = 1800
    dt: float = 1 / 9
    readings_every: int = 3  # label every k-th visited state (neighbours are near-copies)
    held_out_first_seed: int = 9000  # training rooms must not reach it
    wall_band: list[float] = field(default_factory=lambda: [0.4, 1.0])
    min_laps: int = 3
    scheduler: str = ""  # as replay_closed_loop: "" = local processes; tcp://HOST:PORT
    n_workers: int = 2
    models: dict[str, dict[str, Any]] = field(default_factory=_default_models)
    full: dict[str, Any] = field(default_factory=dict)  # the sizes of `pipeline full`

    def __post_init__(self) -> None:
        from pipeline.models.zoo import validate_spec

        check_full_sizes(self, "dagger", fixed=("models",))
        if self.iterations < 1:
            raise ParamsError(f"dagger.iterations must be >= 1, got {self.iterations}")
        for room in self.training_rooms:
            if is_room_name(room) and room.startswith(SET_PREFIX):
                if max(room_set_seeds(room)) >= self.held_out_first_seed:
                    raise ParamsError(f"dagger.training_rooms: {room!r} reaches the held-out "
                                      f"seeds (from {self.held_out_first_seed})")
            elif is_room_name(room):
                raise ParamsError(f"dagger.training_rooms: give generated rooms as a set "
                                  f"'{SET_PREFIX}<first seed>:<count>', got {room!r}")
        for name, spec in self.models.items():
            config = str(spec.get("config", "4"))
            if config not in FEATURE_COUNTS:
                raise ParamsError(f"dagger.models.{name}.config: one of "
                                  f"{sorted(FEATURE_COUNTS)}, got {config!r}")
            rest = {k: v for k, v in spec.items() if k != "config"}
            self.models[name] = {**validate_spec(name, rest, "dagger.models"), "config": config}


def fit_spec(spec: dict, X, y, seed: int) -> Any:
    """The model of ``spec`` fitted on ``(X, y)`` (the same call replays use to rebuild it),
    its controller answers memoised by discrete state (``stored.memoised``)."""
    from pipeline.models.stored import memoised
    from pipeline.models.zoo import build_model

    model_spec = {k: v for k, v in spec.items() if k != "config"}
    return memoised(build_model(model_spec, X.shape[1], {}, seed).fit(X, y))


def _jobs(params: Params, name: str, iteration: int, features: str) -> list[ReplayJob]:
    jobs = []
    for k, room in enumerate(params.training_rooms):
        n_runs = params.runs_per_room
        if room.startswith(SET_PREFIX):
            n_runs *= len(room_set_seeds(room))
        jobs.append(ReplayJob(
            controller=name, scenario=room, seed=params.seed + 100 * iteration + k,
            n_runs=n_runs, n_steps=params.n_steps, dt=params.dt, mapping=ACTION_COMMANDS,
            build=("model", {"features": features}), band=tuple(params.wall_band),
            min_laps=params.min_laps,
            keep_paths=0, record_runs=0, n_starts=params.runs_per_room,
            readings_every=params.readings_every))
    return jobs


def _npz(X, y) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, X=X.to_numpy(dtype=np.float64),
                        columns=np.asarray(list(X.columns), dtype=str),
                        y=np.asarray(y, dtype=str))
    return buffer.getvalue()


def dagger(spec: dict, X0, y0, params: Params, name: str) -> tuple[Any, Any, list[dict]]:
    """The DAgger loop for one model: (final X, final y, per-iteration log)."""
    X, y = X0, np.asarray(y0, dtype=str)
    history = []
    for iteration in range(params.iterations + 1):
        model = fit_spec(spec, X, y, params.seed)
        runs, visited = [], []
        for job in _jobs(params, name, iteration, spec["config"]):
            result = replay(job, load_model=lambda _options, m=model: m)
            runs.extend(result["runs"])
            visited.append(result["visited_readings"])
        readings = np.vstack(visited)
        from pipeline.sim.controllers import ModelController

        learner = ModelController(model, features=spec["config"]).actions(readings)
        entry = {
            "iteration": iteration, "training_samples": int(len(y)),
            "real_log_samples": int(len(y0)),
            "training_rooms_success_rate": float(np.mean([r["success"] for r in runs])),
            "training_rooms_median_in_band": float(np.median(
                [r["in_band_fraction"] for r in runs])),
            "visited_states": int(len(readings)),
            "disagreement_with_demonstrator": float(np.mean(
                learner != demonstrator_labels(readings))),
        }
        history.append(entry)
        if iteration == params.iterations:
            break  # the last model is evaluated, not extended
        X, y = aggregate(X, y, readings, spec["config"])
    return X, y, history


def _one_model(item: tuple, params: Params) -> tuple[bytes, list[dict]]:
    """Module-level (picklable): one model's DAgger loop, in a worker."""
    name, spec, table = item
    X0, y0 = sensor_matrix(table)
    X, y, history = dagger(spec, X0, y0, params, name)
    return _npz(X, y), history


def run(inputs: dict, params: Params) -> dict:
    import functools

    from pipeline.parallel import get_executor

    files: dict[str, bytes] = {}
    meta: dict = {"models": {}, "training_rooms": list(params.training_rooms),
                  "iterations": params.iterations, "seed": params.seed}
    items = [(name, spec, inputs[f"uci_readings_{spec['config']}"])
             for name, spec in params.models.items()]
    # One model per worker: the loops are independent (and each is serial inside).
    with get_executor(params.scheduler or None, params.n_workers) as executor:
        done = executor.map(functools.partial(_one_model, params=params), items)
    for (name, spec, _), (npz, history) in zip(items, done, strict=True):
        for entry in history:
            log.info("dagger: %s iteration %d: %d samples, training rooms %.0f %% success, "
                     "median in band %.2f, disagrees with the rule on %.1f %% of its states",
                     name, entry["iteration"], entry["training_samples"],
                     100 * entry["training_rooms_success_rate"],
                     entry["training_rooms_median_in_band"],
                     100 * entry["disagreement_with_demonstrator"])
        files[f"{name}.npz"] = npz
        meta["models"][name] = {"spec": spec, "file": f"{name}.npz", "history": history}
    files["dagger.json"] = to_json(meta).encode()
    return {"dagger_models": files}


def reduced_for_ci(params: Params) -> Params:
    """The DAgger the closed-loop CI gate trains and gates (tests/stages/test_closed_loop_gate.py
    and ``python -m pipeline baseline --update`` both use this one definition): one iteration
    in uci_room only, so the gate stays about a minute; its held-out verdict would say more
    about the reduction than about DAgger, so it is gated in uci_room alone."""
    return dataclasses.replace(params, iterations=1, training_rooms=["uci_room"],
                               runs_per_room=3, n_steps=900)


def load_dagger_model(folder, name: str) -> Any:
    """A DAgger model rebuilt from its stored training set (for the replay workers)."""
    import json
    from pathlib import Path

    import pandas as pd

    folder = Path(folder)
    meta = json.loads((folder / "dagger.json").read_text())["models"][name]
    with np.load(folder / meta["file"], allow_pickle=False) as data:
        X = pd.DataFrame(data["X"], columns=[str(c) for c in data["columns"]])
        y = data["y"].astype(str)
    return fit_spec(meta["spec"], X, y, json.loads((folder / "dagger.json").read_text())["seed"])


STAGE = Stage(
    name="dagger",
    run=run,
    inputs=("uci_readings_24", "uci_readings_4"),
    outputs=("dagger_models",),
    params_type=Params,
    description="DAgger in training rooms: the rule labels the learned controllers' states",
)
