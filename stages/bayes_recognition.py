"""Stage bayes_recognition: environment recognition from the sensorimotor interaction of two
Bayesian maps. BM_prox (the learned model of stage bayes_maps) follows the board on its left
(FWLeft) in each environment type — simulator scenarios ``env_<type>`` in a dark 10 × 5 m hall —
while BM_light observes Lum, the direction of the brightest light. P(Lum | FWLeft, Env) is
learned on training runs; test runs are recognised by P(Env | Lum, FWLeft) ∝ P(Lum | FWLeft, Env)
per observation, the type drawn at random from that posterior (the published rule) and by its
argmax, and per run from all of its observations. Both terms are reported: the published
Gaussian over Lum and a histogram (which can represent a two-peaked Lum distribution).

Accumulated evidence (``accumulated``): the published recogniser observes Lum over the
behaviour; at each observation k the type is drawn from P(Env | Lum_1..k) ∝ Π_j P(Lum_j | Env)
^(1/τ) (and its argmax), τ chosen on tuning runs by the mean log probability of the true type.
Training, tuning and test placements come from three separate seeds per type, each run from a
generator of its own whose first draws are its placement (the same for every learned map).

Window (``window``): a rule stated beside the published per-step one, the type drawn from the
product over the last ``window`` observations (tempered by ``window_tau``; 0: τ chosen on the
tuning runs, as the accumulated rule's), which
averages single observations' wobble out yet forgets, so it follows a change of type; the
expected hit rate against the window's length (``window_curve``) is reported with it.

Why the per-step rule falls short (issue 9): each rule's expected confusion (the mean posterior
per true type, the drawn rule without the draws' noise), the per-step posterior per Lum value
with the test observations' Lum counts, and the per-step expected hit rate along the board
(x bins of ``x_bin_m``); group ``I02`` recognises I0 and I2 alone on the same observations (the
published situation, where I1 never won).

BM_prox follows the board through the exported map's controller
(``pipeline/models/bayesmap/controller.py``: the progress goal and the argmax, as bayes_maps
judges its followers; ``prox_loop = "published"``: the cells goal, drawn, as published); how
steady it is (``steadiness``: the heading's spread to the board, the steps in band, turning)
is measured on the test runs.

The types are compared in the published groups (each group a recogniser of its own): E0–E2;
E0–E2 with F; H0/H1; I0–I2. Sizes in ``make all`` are reduced (runs per type, steps per run).

Beside the published Lum 0..7, a dark variant (``dark_level``): Lum 8 when no light sensor
reads above the darkness level. In a board's shadow (F, H1) only the hall's dark grey walls
light the sensors, 3-4 counts in F and under one in H1, below the sensor noise (σ 6): the
argmax is uniform in H1 and a broad bump on the robot's right in F, where E1/E2 see their lamp.
Lum 0..7 cannot tell dim from bright or dark; the dark value (far above the hall's light, histogram
term) can, which the published rates for F and H1 need. And what the
light sensors see in I0–I2 (``light_sources``: the brightest sensor's light split into the lamp
seen directly, mirror images and diffuse walls) — the check that the three surfaces differ.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from pipeline.params import check_full_sizes
from pipeline.stage import Stage

if TYPE_CHECKING:  # the simulator imports numba: only inside run() at run time
    from pipeline.sim.koala_runs import Drive

log = logging.getLogger("pipeline")

#: Published recognition rates (Diard et al. 2010), per group and type.
PUBLISHED = {"E": {"E0": 0.70, "E1": 0.70, "E2": 0.70},
             "EF": {"F": 0.86, "E2": 0.45},
             "H": {"H0": 1.0, "H1": 1.0},
             "I": {"I0": 0.90, "I1": 0.0, "I2": 1.0},
             # The published situation of I0 and I2: its I1 (a flat single Gaussian) never
             # won, so I0 and I2 competed with each other alone.
             "I02": {"I0": 0.90, "I2": 1.0}}


def _groups() -> dict[str, tuple[str, ...]]:
    return {"E": ("E0", "E1", "E2"), "EF": ("E0", "E1", "E2", "F"), "H": ("H0", "H1"),
            "I": ("I0", "I1", "I2")}


@dataclass(frozen=True)
class Params:
    seed: int = 0
    train_runs: int = 5
    tune_runs: int = 2
    test_runs: int = 6
    steps: int = 80
    lum_every: int = 2
    start_spread_m: float = 0.5
    dark_level: float = 40.0
    window: int = 5
    window_tau: float = 1.0
    window_curve: tuple[int, ...] = (1, 2, 3, 5, 8, 13, 20)
    x_bin_m: float = 0.4
    #: How BM_prox follows the board: the exported map's controller, or the loop before it.
    prox_loop: Literal["model", "published"] = "model"
    #: The robot placed beside the board and the map told so (a location prior at the
    #: placement, following from the first step), or seeking as from an unknown start.
    placed_start: bool = True
    groups: dict[str, tuple[str, ...]] = field(default_factory=_groups)
    full: dict[str, Any] = field(default_factory=dict)  # the sizes of `pipeline full`

    def __post_init__(self) -> None:
        check_full_sizes(self, "bayes_recognition")
        from pipeline.sim.koala_scenario import load_koala_scenario
        for name in ("train_runs", "tune_runs", "test_runs", "steps", "lum_every", "window"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.window_curve or min(self.window_curve) < 1:
            raise ValueError(f"window_curve: windows >= 1, got {list(self.window_curve)}")
        if self.window_tau < 0:
            raise ValueError(f"window_tau must be >= 0 (0: chosen on the tuning runs), got "
                             f"{self.window_tau}")
        if self.x_bin_m <= 0:
            raise ValueError(f"x_bin_m must be > 0, got {self.x_bin_m}")
        for group, envs in self.groups.items():
            if len(envs) < 2:
                raise ValueError(f"groups.{group}: needs at least 2 types, got {list(envs)}")
            for env in envs:
                load_koala_scenario(f"env_{env}")


def _trace(bm, env: str, members: tuple, term, params: Params, drive: Drive,
           sectors: np.ndarray, hold: int, rng: np.random.Generator) -> bytes:
    """One run in ``env`` with the group's recogniser updating P(Env | Lum so far), as an NPZ
    trace (stage record turns it into a recording)."""
    import io

    from pipeline.evaluation.koala_interaction import follow_and_observe
    from pipeline.sim.koala_scenario import load_koala_scenario

    trace: dict = {}
    follow_and_observe(bm, env, rng, params.steps, params.lum_every, params.start_spread_m,
                       drive, sectors, hold, trace, placed=params.placed_start)
    lum = np.asarray(trace["Lum"], dtype=np.float64)
    log_post = np.zeros(len(members))
    env_post = np.full((len(lum), len(members)), np.nan)  # NaN until the first observation
    for k in np.flatnonzero(np.isfinite(lum)):
        log_post += np.log(term.table_[:, int(lum[k])])
        p = np.exp(log_post - log_post.max())
        env_post[k] = p / p.sum()
    sc = load_koala_scenario(f"env_{env}")
    arrays = {key: np.asarray(trace[key], dtype=np.float64) for key in
              ("pose", "Dir", "Prox", "Lum", "Rot", "action_probability", "ir", "belief",
               "action_distribution")}
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays, env_posterior=env_post, members=np.array(members),
                        behaviour=np.full(len(lum), "FWLeft"), environment=np.array(env),
                        dt=np.array(drive.dt), segments=np.asarray(sc.segments, np.float64),
                        lamps=np.asarray(sc.lights, np.float64).reshape(-1, 2))
    return buffer.getvalue()


def _rates(m: np.ndarray) -> list[float]:
    return (np.diag(m) / np.maximum(m.sum(axis=1), 1)).tolist()


def _drawn_from(post: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    u = rng.random(len(post))[:, None]
    return np.minimum(np.sum(np.cumsum(post, axis=1) < u, axis=1), post.shape[1] - 1)


def _by_x(x: np.ndarray, y: np.ndarray, p_true: np.ndarray, lum: np.ndarray, n: int,
          bin_m: float) -> dict:
    """Where along the board the per-step rule goes wrong: per type and x bin of ``bin_m``,
    the observations, the drawn rule's expected hit rate (mean P(true | Lum)) and the most
    frequent Lum (None where a type has no observation in a bin)."""
    lo, hi = math.floor(x.min() / bin_m), math.ceil(x.max() / bin_m)
    edges = np.arange(lo, max(hi, lo + 1) + 1) * bin_m
    b = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    counts = np.zeros((n, len(edges) - 1), dtype=np.int64)
    np.add.at(counts, (y, b), 1)
    rate: list[list[float | None]] = []
    mode: list[list[int | None]] = []
    for t in range(n):
        rate.append([float(p_true[(y == t) & (b == j)].mean()) if counts[t, j] else None
                     for j in range(len(edges) - 1)])
        mode.append([int(np.bincount(lum[(y == t) & (b == j)]).argmax()) if counts[t, j]
                     else None for j in range(len(edges) - 1)])
    return {"edges": edges.round(6).tolist(), "counts": counts.tolist(), "expected": rate,
            "lum_mode": mode}


def _recognise(term, runs: dict, members: tuple, draw_rng: np.random.Generator,
               params: Params, window_rng: np.random.Generator,
               xs: dict | None = None) -> dict:
    """Drawn, argmax and per-run confusion of a fitted term on the test runs; and the same
    with the evidence accumulated over the run (P(Env | Lum_1..k) at each observation k, a
    product of the per-observation likelihoods tempered by ``tau``, chosen on the tuning
    runs), and over a window of the last ``params.window`` observations (tempered by
    ``params.window_tau``, or its own tau on the tuning runs; drawn from ``window_rng``).
    Beside each drawn rule its expectation (the mean posterior per true type: the hit rate
    without the draws' noise, and the mass each type takes from the true one), the per-step
    posterior per Lum value with the test observations' Lum counts, and (``xs``: the test
    observations' x) the per-step expected hit rate along the board."""
    from pipeline.models.bayesmap.interaction import (
        accumulated_posteriors,
        choose_tau,
        confusion,
        expected_confusion,
        windowed_posteriors,
    )

    n = len(members)
    test_runs = [r for e in members for r in runs[e]["test"]]
    test_truth = [i for i, e in enumerate(members) for _ in runs[e]["test"]]
    test_x = np.concatenate(test_runs)
    test_y = np.concatenate([np.full(len(r), t) for r, t in zip(test_runs, test_truth,
                                                                 strict=True)])
    drawn = confusion(test_y, term.draw(test_x[:, None], draw_rng), n)
    argmax = confusion(test_y, term.predict(test_x[:, None]), n)
    per_run = confusion(test_truth, [int(np.argmax(term.run_posterior(r))) for r in test_runs],
                        n)
    step_post = [term.predict_proba(r[:, None]) for r in test_runs]
    step_expected = expected_confusion(step_post, test_truth, n)
    tune = [r for e in members for r in runs[e]["tune"]]
    tune_truth = [i for i, e in enumerate(members) for _ in runs[e]["tune"]]
    tau = choose_tau(term.table_, tune, tune_truth)
    acc_runs = [accumulated_posteriors(term.table_, r, tau) for r in test_runs]
    post = np.concatenate(acc_runs)
    u = draw_rng.random(len(post))[:, None]
    acc_drawn = confusion(test_y, np.minimum(np.sum(np.cumsum(post, axis=1) < u, axis=1),
                                             n - 1), n)
    acc_argmax = confusion(test_y, np.argmax(post, axis=1), n)
    acc_expected = expected_confusion(acc_runs, test_truth, n)
    def window_tau(w: int) -> float:  # fixed, or (0) chosen on the tuning runs
        return (choose_tau(term.table_, tune, tune_truth, window=w) if params.window_tau == 0
                else float(params.window_tau))

    w_tau = window_tau(params.window)
    w_runs = [windowed_posteriors(term.table_, r, params.window, w_tau) for r in test_runs]
    w_post = np.concatenate(w_runs)
    w_drawn = confusion(test_y, _drawn_from(w_post, window_rng), n)
    w_expected = expected_confusion(w_runs, test_truth, n)
    curve = []
    for w in params.window_curve:
        t_w = window_tau(w)
        e_w = expected_confusion([windowed_posteriors(term.table_, r, w, t_w)
                                  for r in test_runs], test_truth, n)
        curve.append({"window": int(w), "tau": t_w, "expected_rates": np.diag(e_w).tolist()})
    lum_values = np.arange(term.n_lum)
    out = {"table": term.table_.tolist(),
           "drawn": {"confusion": drawn.tolist(), "rates": _rates(drawn),
                     "expected": step_expected.tolist(),
                     "expected_rates": np.diag(step_expected).tolist()},
           "argmax": {"confusion": argmax.tolist(), "rates": _rates(argmax)},
           "per_run": {"confusion": per_run.tolist(), "rates": _rates(per_run)},
           "accumulated": {"tau": tau,
                           "drawn": {"confusion": acc_drawn.tolist(),
                                     "rates": _rates(acc_drawn),
                                     "expected_rates": np.diag(acc_expected).tolist()},
                           "argmax": {"confusion": acc_argmax.tolist(),
                                      "rates": _rates(acc_argmax)}},
           "window": {"window": params.window, "tau": w_tau,
                      "drawn": {"confusion": w_drawn.tolist(), "rates": _rates(w_drawn),
                                "expected": w_expected.tolist(),
                                "expected_rates": np.diag(w_expected).tolist()},
                      "argmax": {"confusion": confusion(test_y, np.argmax(w_post, axis=1),
                                                        n).tolist(),
                                 "rates": _rates(confusion(test_y, np.argmax(w_post, axis=1),
                                                           n))},
                      "curve": curve},
           "by_lum": {"counts": [np.bincount(np.concatenate(runs[e]["test"]),
                                             minlength=term.n_lum).tolist() for e in members],
                      "posterior": term.predict_proba(lum_values[:, None]).T.tolist()}}
    if xs is not None:
        x = np.concatenate([np.concatenate(xs[e]["test"]) for e in members])
        p_true = np.concatenate(step_post)[np.arange(len(test_y)), test_y]
        out["by_x"] = _by_x(x, test_y, p_true, test_x, n, params.x_bin_m)
    return out


def _steadiness(steady: dict[str, list]) -> dict:
    """How steady the follower is over the test runs, per type and pooled: the spread (std,
    degrees) and mean |.| of the heading relative to the board's direction, the fraction of
    steps with the board in the goal band on the follower's side, the fraction turning, the
    distance to the nearest wall (mean, std, m)."""
    def one(rows: list) -> dict:
        a = np.asarray(rows, dtype=np.float64).reshape(-1, 4)
        return {"steps": len(a), "heading_std_deg": float(np.degrees(a[:, 0].std())),
                "heading_abs_mean_deg": float(np.degrees(np.abs(a[:, 0]).mean())),
                "in_band_fraction": float(a[:, 1].mean()),
                "turning_fraction": float(a[:, 2].mean()),
                "distance_mean_m": float(a[:, 3].mean()), "distance_std_m": float(a[:, 3].std())}

    out = {env: one(rows) for env, rows in steady.items()}
    out["all"] = one([r for rows in steady.values() for r in rows])
    return out


def _fit(runs: dict, members: tuple, kind: str, n_lum: int):
    from pipeline.models.bayesmap.interaction import LumGivenEnv

    train_x = np.concatenate([np.concatenate(runs[e]["train"]) for e in members])
    train_y = np.concatenate([np.full(sum(map(len, runs[e]["train"])), i)
                              for i, e in enumerate(members)])
    return LumGivenEnv(len(members), kind, n_lum=n_lum).fit(train_x[:, None], train_y)


def run(inputs: dict, params: Params) -> dict:
    import json

    from pipeline.evaluation.koala_interaction import follow_and_observe, light_sources
    from pipeline.models.bayesmap.controller import hold_steps, with_loop
    from pipeline.models.bayesmap.interaction import N_LUM, LumGivenEnv, lum_sectors, with_dark
    from pipeline.models.bayesmap.prox_map import BMProx
    from pipeline.sim.koala import SENSOR_ANGLES_DEG
    from pipeline.sim.koala_runs import Drive, child_seed

    # The published loop of these runs had no seeking phase (they start beside the board).
    bm = with_loop(BMProx.from_json(json.dumps(inputs["bayesmap_prox_model"])), params.prox_loop,
                   seek=False)
    drive = Drive()
    hold = hold_steps(bm.dt, drive.dt)
    sectors = lum_sectors(np.asarray(SENSOR_ANGLES_DEG))
    envs = sorted({e for g in params.groups.values() for e in g})
    seeds = np.random.SeedSequence(params.seed).spawn(len(envs) + 1)
    runs: dict[str, dict[str, list[np.ndarray]]] = {}
    dark_runs: dict[str, dict[str, list[np.ndarray]]] = {}
    xs: dict[str, dict[str, list[np.ndarray]]] = {}  # the robot's x at each observation
    steady: dict[str, list] = {}  # the test runs' (heading to the board, in band, turning)
    for env, seq in zip(envs, seeds[:-1], strict=True):
        runs[env], dark_runs[env], xs[env] = {}, {}, {}
        # Training, tuning and test placements from three separate seeds.
        for part, n, part_seed in zip(("train", "tune", "test"),
                                      (params.train_runs, params.tune_runs, params.test_runs),
                                      seq.spawn(3), strict=True):
            runs[env][part], dark_runs[env][part], xs[env][part] = [], [], []
            for i in range(n):
                # A generator per run, the start its first draw: no map's action draws (their
                # number follows the map's dt) move a later run's placement.
                rng = np.random.default_rng(child_seed(part_seed, i))
                levels: list[float] = []
                positions: list[np.ndarray] = []
                lums = follow_and_observe(bm, env, rng, params.steps, params.lum_every,
                                          params.start_spread_m, drive, sectors, hold,
                                          levels=levels, positions=positions,
                                          steadiness=steady.setdefault(env, [])
                                          if part == "test" else None,
                                          placed=params.placed_start)
                runs[env][part].append(lums)
                xs[env][part].append(np.asarray(positions).reshape(-1, 2)[:, 0])
                dark_runs[env][part].append(with_dark(lums, np.asarray(levels),
                                                      params.dark_level))
    draw_rng = np.random.default_rng(seeds[-1])
    dark_rng = np.random.default_rng(np.random.SeedSequence(params.seed).spawn(len(envs) + 2)[-1])
    # The window rule's draws: a generator of their own (the other rules' draws stay as they
    # were), one per model.
    window_rngs = {kind: np.random.default_rng(s) for kind, s in zip(
        ("gaussian", "histogram", "dark"),
        np.random.SeedSequence(params.seed).spawn(len(envs) + 3)[-1].spawn(3), strict=True)}
    out: dict = {"lum_histograms": {e: np.bincount(np.concatenate(r["train"] + r["test"]),
                                                   minlength=N_LUM).tolist()
                                    for e, r in runs.items()},
                 "groups": {}, "published": PUBLISHED}
    for group, members in params.groups.items():
        res = {"types": list(members)}
        for kind in ("gaussian", "histogram"):
            res[kind] = _recognise(_fit(runs, members, kind, N_LUM), runs, members, draw_rng,
                                   params, window_rngs[kind], xs)
        # The dark variant (Lum 0..8) draws from its own generator: the published variant's
        # draws stay as they were.
        res["dark"] = _recognise(_fit(dark_runs, members, "histogram", N_LUM + 1), dark_runs,
                                 members, dark_rng, params, window_rngs["dark"], xs)
        out["groups"][group] = res
        log.info("bayes_recognition: %s: drawn %s, argmax %s (gaussian); argmax %s (histogram);"
                 " drawn %s (dark value); accumulated drawn %s (gaussian, tau %g), %s (dark);"
                 " window %d drawn %s (gaussian)",
                 group, np.round(res["gaussian"]["drawn"]["rates"], 2).tolist(),
                 np.round(res["gaussian"]["argmax"]["rates"], 2).tolist(),
                 np.round(res["histogram"]["argmax"]["rates"], 2).tolist(),
                 np.round(res["dark"]["drawn"]["rates"], 2).tolist(),
                 np.round(res["gaussian"]["accumulated"]["drawn"]["rates"], 2).tolist(),
                 res["gaussian"]["accumulated"]["tau"],
                 np.round(res["dark"]["accumulated"]["drawn"]["rates"], 2).tolist(),
                 params.window, np.round(res["gaussian"]["window"]["drawn"]["rates"], 2).tolist())
    out["steadiness"] = _steadiness(steady)
    log.info("bayes_recognition: follower (%s loop): heading spread %.1f deg, in band %.2f, "
             "turning %.2f of the steps", params.prox_loop,
             out["steadiness"]["all"]["heading_std_deg"],
             out["steadiness"]["all"]["in_band_fraction"],
             out["steadiness"]["all"]["turning_fraction"])
    out["dark_fraction"] = {e: float(np.mean(np.concatenate(r["train"] + r["test"]) == N_LUM))
                            for e, r in dark_runs.items()}
    out["light_sources"] = {e: light_sources(e, 11) for e in ("I0", "I1", "I2") if e in runs}
    group, members = next(iter(params.groups.items()))
    term = LumGivenEnv(len(members), "histogram").fit(
        np.concatenate([np.concatenate(runs[e]["train"]) for e in members])[:, None],
        np.concatenate([np.full(sum(map(len, runs[e]["train"])), i)
                        for i, e in enumerate(members)]))
    trace = _trace(bm, members[0], members, term, params, drive, sectors, hold,
                   np.random.default_rng(seeds[-1].spawn(1)[0]))
    out["recording"] = {"group": group, "environment": members[0]}
    out["params"] = {"train_runs": params.train_runs, "tune_runs": params.tune_runs,
                     "test_runs": params.test_runs,
                     "steps": params.steps, "lum_every": params.lum_every,
                     "observations_per_run": math.ceil(params.steps / params.lum_every),
                     "dark_level": params.dark_level, "window": params.window,
                     "window_tau": params.window_tau,
                     "x_bin_m": params.x_bin_m, "prox_loop": params.prox_loop,
                     "placed_start": params.placed_start,
                     "decision": bm.decision.to_dict(), "wall_goal": bm.wall_goal}
    return {"bayes_recognition": out, "bayes_trace": trace}


STAGE = Stage(
    name="bayes_recognition",
    run=run,
    inputs=("bayesmap_prox_model",),
    outputs=("bayes_recognition", "bayes_trace"),
    params_type=Params,
    description="environment recognition from BM_prox driving and BM_light observing",
)

if __name__ == "__main__":  # --full: the sizes of its params.toml [.full] table
    from pipeline.full_size import main

    main(STAGE.name)
