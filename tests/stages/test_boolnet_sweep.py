import numpy as np
import pytest

from pipeline.parallel import DaskExecutor, SerialExecutor
from pipeline.params import ParamsError, build
from stages.boolnet_sweep import Params, make_jobs


def _params(**kw) -> Params:
    base = dict(processes=["input_rewiring", "incremental"], biases=[0.79], reevaluate=[0.0, 0.2],
                n_runs=2, n_tests=3, test_steps=25, remeasure_tests=1, n_chunks=1)
    return build(Params, {**base, **kw}, "boolnet_sweep")


def test_jobs_cover_processes_biases_runs_and_settings():
    jobs = make_jobs(_params(biases=[0.5, 0.79], n_chunks=2))
    assert len(jobs) == 4  # 2 re-evaluation settings × 2 chunks
    cells = [(p, b, j.reevaluate) for j in jobs for p, b in zip(j.processes, j.biases,
                                                                  strict=True)]
    assert len(cells) == 2 * 2 * 2 * 2 and len(set(cells)) == 8
    full = make_jobs(_params(preset="full", n_chunks=1))
    assert len(full[0].processes) == 2 * 50 and full[0].n_tests == 30
    assert make_jobs(_params(preset="full", n_nodes=100))[0].n_tests == 120


def test_unknown_process_and_preset_are_rejected():
    with pytest.raises(ParamsError, match="bit_flop"):
        _params(processes=["bit_flop"])
    with pytest.raises(ParamsError, match="preset"):
        _params(preset="huge")


def test_local_and_dask_local_cluster_give_identical_results():
    from distributed import LocalCluster

    from pipeline.evaluation.boolnet_runs import run_job

    jobs = make_jobs(_params())
    with SerialExecutor() as ex:
        local = ex.map(run_job, jobs)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, \
            DaskExecutor(cluster.scheduler_address) as ex:
        remote = ex.map(run_job, jobs)
    for a, b in zip(local, remote, strict=True):
        assert a["robots"] == b["robots"]
        for name, value in a["champions"].items():
            np.testing.assert_array_equal(value, b["champions"][name])
    robots = [r for res in local for r in res["robots"]]
    assert len(robots) == 2 * 2 * 2
    for r in robots:
        assert len(r["fitness"]) == 3 and 0.0 <= r["remeasured"] <= 1.0
        assert r["champion_fitness"][-1] >= 0.0


def test_stage_writes_summary_and_box_plots():
    from stages.boolnet_sweep import run

    out = run({}, _params(scheduler="serial", reevaluate=[0.2]))
    summary = out["boolnet_sweep"]["summary"]
    assert {c["process"] for c in summary["cells"]} == {"input_rewiring", "incremental"}
    assert "reeval_0.2" in summary["headline"]
    files = out["boolnet_figures"]
    assert files["recorded_reeval0.2.png"].startswith(b"\x89PNG")
    assert "size_growth.png" in files and any(k.endswith(".npz") for k in files)
    best = summary["best_networks"]
    assert len(best) == 4 and all(b["free_cycle"] >= 1 and b["derrida"] >= 0 for b in best)
    # boolforge's census finds at least one free-space attractor; its exact Derrida value lies
    # within the sampled value's reach (200 pairs: SE < 0.1 for these networks).
    assert all(b["free_attractors"] == len(b["free_attractor_lengths"]) >= 1 for b in best)
    assert all(abs(b["derrida_exact"] - b["derrida"]) < 0.4 for b in best)
    scores = [b["remeasured"] for b in best]
    assert scores == sorted(scores, reverse=True)


def test_trace_of_best_and_worst_for_the_recording(tmp_path):
    from pipeline.record.traces import BOOLNET_KEYS, read_trace
    from stages.boolnet_sweep import run

    out = run({}, _params(scheduler="serial", reevaluate=[0.0], processes=["random"]))
    assert not any(k.endswith(".rrd") for k in out["boolnet_figures"])  # stage record's now
    path = tmp_path / "trace.npz"
    path.write_bytes(out["boolnet_trace"])
    trace = read_trace(path, BOOLNET_KEYS)
    labels = list(trace["labels"])
    assert labels[0].startswith("best_random") and labels[1].startswith("worst_random")
    assert trace["poses"].shape == (25, 2, 3) and trace["readings"].shape == (25, 2, 24)
    assert trace["test_fitness"].shape == (2, 3)
    robots = out["boolnet_sweep"]["robots"]
    scores = [r["remeasured"] for r in robots]
    np.testing.assert_allclose(trace["remeasured"], [max(scores), min(scores)])


def test_incremental_from_9_nodes_runs_in_a_job_of_its_own():
    from pipeline.evaluation.boolnet_runs import run_job

    params = _params(processes=["input_rewiring", "incremental_from_9"], reevaluate=[0.0],
                     from_9_tests=4)
    jobs = make_jobs(params)
    assert [(j.n_nodes, j.n_tests, set(j.processes)) for j in jobs] == [
        (25, 3, {"input_rewiring"}), (9, 4, {"incremental_from_9"})]
    full = make_jobs(_params(processes=["incremental_from_9"], preset="full", reevaluate=[0.0]))
    assert full[0].n_tests == 18 and full[0].n_nodes == 9
    full_100 = make_jobs(_params(processes=["incremental_from_9"], preset="full", n_nodes=100,
                                 reevaluate=[0.0]))
    assert full_100[0].n_tests == 54
    robots = run_job(jobs[1])["robots"]
    for r in robots:
        assert r["process"] == "incremental_from_9" and r["n_nodes"][0] in (9, 10)
        assert r["n_nodes"] == sorted(r["n_nodes"]) and r["n_nodes"][-1] <= 9 + 4
