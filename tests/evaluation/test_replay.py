"""Closed-loop replay: controllers drive simulated robots; sweeps are executor-independent."""

from __future__ import annotations

import functools
import json

import numpy as np
from distributed import Client, LocalCluster

from pipeline.evaluation.replay import ReplayJob, replay
from pipeline.parallel import get_executor
from pipeline.sim.controllers import ACTION_COMMANDS
from stages import discretise, fit_bayesnet
from stages.replay_closed_loop import controller_options, load_stored_model


def _job(**kw) -> ReplayJob:
    base = {"controller": "rule", "scenario": "uci_room", "seed": 3, "n_runs": 4,
            "n_steps": 1200, "dt": 1 / 9, "mapping": ACTION_COMMANDS}
    return ReplayJob(**{**base, **kw})


def test_the_labelling_rule_follows_the_wall_clockwise_without_collisions():
    result = replay(_job())
    for run in result["runs"]:
        assert run["collisions"] == 0
        assert run["laps"] >= 2  # 133 s: about 2-3 laps of the UCI-like room
        assert 0.4 < run["wall_distance_mean"] < 1.0  # the left arc, as in the real log
    assert result["summary"]["n_runs"] == 4


def test_a_bayesnet_trained_on_the_real_log_drives_like_the_rule(repo_graph, uci_inputs):
    states = discretise.run(uci_inputs, repo_graph.params["discretise"])
    networks = json.loads(json.dumps(
        fit_bayesnet.run(states, repo_graph.params["fit_bayesnet"])["bayesnet_models"]))
    build = controller_options({"kind": "bayesnet", "config": "4"},
                               {"bayesnet_models": networks})
    result = replay(_job(controller="bn", build=build), load_stored_model)
    assert all(r["collisions"] == 0 and r["laps"] >= 2 for r in result["runs"])


def test_sweep_results_are_identical_on_every_executor():
    jobs = [_job(seed=s, n_runs=2, n_steps=150) for s in (0, 1)]
    run = functools.partial(replay, load_model=None)
    with get_executor("serial") as serial:
        expected = serial.map(run, jobs)
    with (LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                       dashboard_address=None) as cluster, Client(cluster),
          get_executor(cluster.scheduler_address) as dask):
        got = dask.map(run, jobs)
    for a, b in zip(expected, got, strict=True):
        assert a["runs"] == b["runs"]
        np.testing.assert_array_equal(a["paths"][0], b["paths"][0])
    assert expected[0]["runs"] != expected[1]["runs"]  # different seeds, different starts
