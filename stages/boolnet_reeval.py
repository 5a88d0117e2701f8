"""Stage boolnet_reeval: the champion re-evaluation protocol on Braccini et al.'s setting.

Their raw data (N = 100, p = 0.79, 100 runs of 1.44 M steps = 1,200 tests of 1,200 steps)
record a median best of 0.87 and 78 % of runs ≥ 0.7 under the accept-if-strictly-better rule,
where a lucky noisy test holds the title for ever. Here the same runs go with and without the
(1+1)-online champion re-evaluation (probability 0.2, its fitness replaced), and every final
champion is measured again on fresh tests: the goal is a re-measured median ≥ 0.87 with ≥ 85 %
of runs ≥ 0.7. ``make all`` runs a reduced size (params.toml); ``make boolnet-reeval-full``
the published one. Jobs are BoolnetJobs of the sweep (local processes or Dask, same results).

The setting is theirs (their public code and .argos file), not the thesis' that the sweep
uses: every one of the 24 proximity sensors is an input node (``block = 1``), the wheels run
at 5 cm/s, noise 0.01, a 2.9 m arena with a 1 m box and one fixed start (``arena_braccini``),
p_max saturated above 0.9, every step scored, 1..6 sensors re-mapped to any node per
attempt (``input_remap``), and a new champion run once more before it is edited
(``rerun_winner``). The thesis' coupling stays one parameter change away (block = 4, speed
0.15, noise 0.03, arena_thesis, input_rewiring, saturate 1.0, unscored 1, rerun false).

Variants (``[boolnet_reeval.variants.NAME]``) change the adaptation rule: racing
(``confirm``), an elitist archive judged on fresh tests (``archive``), a final race of its top
entries (``race_tests``), resets to a new random network (``reset_after``), a search shortened
to keep the judge's and the race's tests within ``n_tests`` (``within_budget``), and another
setting's seeds for a paired comparison (``paired_with``).

At full size two yardsticks run on the goal setting: a hand-written reactive avoider
(``ceiling_robots``) and a batched search over lookup tables from 6 block bits to the wheels
(``table_generations``, pipeline/evaluation/boolnet_table_search.py): how high any
memoryless (or one-bit-memory) controller on that coupling re-measures. Alone:
``python -m pipeline.boolnet_ceiling_cli`` -> build/full/boolnet/table_ceiling.json.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.evaluation.boolnet_params import PROCESS_NAMES, check_common, run_jobs
from pipeline.params import ParamsError, check_full_sizes
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
#: Braccini et al.: 100 runs of 1.44 M steps (1,200 tests of 1,200 steps).
FULL = {"n_runs": 100, "n_tests": 1200}
#: What a ``[boolnet_reeval.variants.NAME]`` table may change (``reevaluate`` is required).
VARIANT_KEYS = ("reevaluate", "collision", "friction", "recovery_steps", "combine",
                "fitness_lag", "zero_state", "confirm", "restart_after", "archive",
                "archive_min_evals", "archive_every", "archive_tests", "fallback",
                "remeasure_random", "archive_min_judged", "race_tests", "race_top",
                "race_trial", "reset_after", "reset_below", "within_budget", "paired_with")


@dataclass(frozen=True)
class Params:
    seed: int = 0
    preset: str = "reduced"  # "full": 100 runs × 1,200 tests
    processes: list[str] = field(default_factory=lambda: ["input_remap"])
    biases: list[float] = field(default_factory=lambda: [0.79])
    reevaluate: list[float] = field(default_factory=lambda: [0.0, 0.2])
    n_nodes: int = 100
    n_runs: int = 6
    n_tests: int = 8
    test_steps: int = 1200
    remeasure_tests: int = 1
    noise: float = 0.01
    arena: str = "arena_braccini"
    generalisation_arena: str = "arena_thesis_clutter"
    block: int = 1  # proximity sensors per input node (the thesis: 4)
    speed: float = 0.05  # m/s, a wheel that is on (the thesis: 0.15)
    saturate: float = 0.9  # p_max counts as 1 above this (the thesis: 1.0, no saturation)
    unscored_steps: int = 0  # the thesis' code: 1
    rerun_winner: bool = True  # a new champion runs once more before it is edited
    collision: str = "stop"  # "slide": a blocked move keeps its part along the obstacle
    # "slide" with Coulomb friction: ARGoS' dynamics2d, foot-bot 0.7 × wall 0.1 = 0.07
    friction: float = 0.0
    # (1+1)-online's recovery period: with re-evaluation, the first steps of every test go
    # unscored, so a network is not charged for where the previous one left the robot.
    recovery_steps: int = 0
    # With re-evaluation: "replace" the champion's record by its new score ((1+1)-online) or
    # keep the "mean" of all its evaluations (a (1+1)-online variant).
    combine: str = "replace"
    fitness_lag: bool = False  # their code: a step's readings scored with the last wheels
    zero_state: bool = False  # their code: every node starts at 0 (ours: random)
    # A challenger that beats the record runs again while its mean stays above it, and is kept
    # once that has held over ``confirm`` tests (racing; pipeline/models/boolnet/adaptation.py).
    confirm: int = 1
    # (1+1)-online's restart with the champion kept: after this many tests without a winning
    # challenger, the next challenger is a whole new random network (0 = never).
    restart_after: int = 0
    # The elitist archive (pipeline/models/boolnet/adaptation.py): the run reports the best
    # champion it has seen, not the last. "mean": scored by the mean of its evaluations as
    # champion, once they are ``archive_min_evals``; "remeasure": judged every
    # ``archive_every`` tests on ``archive_tests`` fresh tests (extra robot-tests, counted);
    # ``fallback`` = δ ≥ 0: a champion δ below the archive's score hands over to the archived
    # network (a restart from the elite). "off" (the default): the last champion.
    archive: str = "off"
    archive_min_evals: int = 8
    archive_every: int = 50
    archive_tests: int = 2
    archive_min_judged: int = 1  # "remeasure": judgements before a champion may enter
    fallback: float = -1.0
    # Also re-measure the champions from random start poses (not the arena's fixed start).
    remeasure_random: bool = False
    # A final race ("remeasure" archive): the archive keeps its ``race_top`` k best judged
    # champions, and after the search each runs ``race_tests`` // k more fresh tests; the
    # run reports the best race mean (0 = off).
    race_tests: int = 0
    race_top: int = 5
    # Tests per race trial: each trial starts again from the arena's start and the entry's
    # stored state, as the re-measurement does (0: one run of race_tests // race_top tests).
    race_trial: int = 0
    # Montanier & Bredeche's restart: after ``reset_after`` tests without a win while the
    # champion's record is below ``reset_below``, the search starts again from a new random
    # network (the archive keeps the elite; 0 = never).
    reset_after: int = 0
    reset_below: float = 1.0
    # The search shortened so that its tests, the judge's and the race's are ≤ n_tests.
    within_budget: bool = False
    # A variant on the seeds of another setting (its name): the same initial networks and
    # streams, so the same search until the options make it differ (a paired comparison).
    paired_with: str = ""
    # Protocol variants run beside the ``reevaluate`` settings (same sizes and coupling), each
    # a table of VARIANT_KEYS overrides; their numbers go under summary["variants"][NAME].
    variants: dict[str, dict[str, Any]] = field(default_factory=dict)
    # The setting whose re-measured fitness fills the goal rows (a reevaluate key or a variant).
    goal_setting: str = "reeval_0.2"
    # Robots running a hand-written reactive avoider on the goal setting's coupling and
    # fresh tests (pipeline/evaluation/boolnet_ceiling.py): a yardstick; 0 = not run.
    ceiling_robots: int = 0
    # The search over lookup tables (pipeline/evaluation/boolnet_table_search.py) on the goal
    # setting's arena and fitness, seen through ``table_block``-sensor blocks (4: 6 bits, 64
    # patterns): generations of ``table_robots`` robots (5 lines: 2 from random tables, one
    # from the reactive avoider, two with one bit of memory); 0 = not run (make all).
    table_generations: int = 0
    table_block: int = 4
    table_robots: int = 320
    n_chunks: int = 1  # jobs per re-evaluation setting
    scheduler: str = ""
    n_workers: int = 2
    full: dict[str, Any] = field(default_factory=dict)  # [.full]: preset = "full"

    def __post_init__(self) -> None:
        check_full_sizes(self, "boolnet_reeval")
        # The protocol's runs all start at n_nodes: no incremental_from_9 label here.
        check_common(self.preset, self.processes, self.biases, self.reevaluate,
                     (*PROCESS_NAMES[:6], "input_remap"))
        if self.block not in (1, 2, 3, 4, 6, 8, 12, 24) or self.n_nodes < 24 // self.block + 2:
            raise ParamsError(f"block must divide the 24 proximity sensors and n_nodes hold "
                              f"their inputs and 2 outputs, got block={self.block}, "
                              f"n_nodes={self.n_nodes}")
        if self.collision not in ("stop", "slide"):
            raise ParamsError(f"collision must be 'stop' or 'slide', got {self.collision!r}")
        if not self.friction >= 0.0:
            raise ParamsError(f"friction must be ≥ 0, got {self.friction}")
        if self.combine not in ("replace", "mean"):
            raise ParamsError(f"combine must be 'replace' or 'mean', got {self.combine!r}")
        if self.archive not in ("off", "mean", "remeasure") or min(
                self.archive_min_evals, self.archive_every, self.archive_tests,
                self.archive_min_judged) < 1 or (
                self.fallback >= 0.0 and self.archive == "off"):
            raise ParamsError(f"archive must be 'off', 'mean' or 'remeasure' with "
                              f"archive_min_evals, archive_every, archive_tests ≥ 1 and a "
                              f"fallback only with an archive, got {self.archive!r}, "
                              f"{self.archive_min_evals}, {self.archive_every}, "
                              f"{self.archive_tests}, {self.fallback}")
        if self.race_tests < 0 or self.race_top < 1 or self.reset_after < 0 or not (
                0 <= self.race_trial <= max(1, self.race_tests // self.race_top)) or (
                self.race_tests > 0 and (self.archive != "remeasure"
                                         or self.race_tests < self.race_top)):
            raise ParamsError(f"race_tests ≥ race_top ≥ 1 need archive = 'remeasure' "
                              f"(race_tests = 0: no race), reset_after ≥ 0, got "
                              f"{self.race_tests}, {self.race_top}, {self.archive!r}, "
                              f"{self.reset_after}")
        if self.restart_after < 0 or self.confirm < 1:
            raise ParamsError(f"need restart_after ≥ 0 and confirm ≥ 1, got "
                              f"{self.restart_after}, {self.confirm}")
        if not (self.speed > 0.0 and 0.0 < self.saturate <= 1.0
                and 0 <= self.unscored_steps + self.recovery_steps < self.test_steps
                and min(self.unscored_steps, self.recovery_steps) >= 0):
            raise ParamsError(f"need speed > 0, 0 < saturate ≤ 1 and 0 ≤ unscored_steps, "
                              f"recovery_steps with their sum < test_steps, got {self.speed}, "
                              f"{self.saturate}, {self.unscored_steps}, {self.recovery_steps}")
        for name, table in self.variants.items():
            unknown = set(table) - set(VARIANT_KEYS)
            if unknown or "reevaluate" not in table:
                raise ParamsError(f"variants.{name}: needs reevaluate and may only set "
                                  f"{', '.join(VARIANT_KEYS)}, got {sorted(table)}")
            if name.startswith("reeval_"):
                raise ParamsError(f"variants.{name}: reeval_* names the reevaluate settings")
            if table.get("paired_with", "") not in ("", *self.setting_names()) or table.get(
                    "paired_with") == name:
                raise ParamsError(f"variants.{name}: paired_with names another setting, got "
                                  f"{table['paired_with']!r}")
            self.variant(name)  # its checks
        if not (self.goal_setting.startswith("reeval_") or self.goal_setting in self.variants):
            raise ParamsError(f"goal_setting {self.goal_setting!r} is neither reeval_P nor "
                              f"one of the variants ({', '.join(self.variants) or 'none'})")
        if self.ceiling_robots > 0 and self.block != 1:
            raise ParamsError("ceiling_robots: the reactive avoider reads every sensor "
                              "(block = 1)")
        if self.table_generations < 0 or self.table_block not in (3, 4, 6, 8, 12, 24) \
                or self.table_robots < 5 * 17:
            raise ParamsError("table search: generations ≥ 0, table_block ≥ 3 dividing 24 "
                              "(at most 256 patterns), table_robots ≥ 85 (5 lines of 17)")
        if min(self.n_runs, self.n_tests, self.test_steps, self.n_chunks,
               self.remeasure_tests) < 1:
            raise ParamsError("n_runs, n_tests, test_steps, n_chunks and remeasure_tests must "
                              "be ≥ 1 (the protocol is the re-measured fitness)")

    def variant(self, name: str) -> Params:
        """The parameters of variant ``name``: these, with its overrides, as one setting."""
        table = dict(self.variants[name])
        reeval = float(table.pop("reevaluate"))
        return dataclasses.replace(self, **table, reevaluate=[reeval], variants={}, full={},
                                   goal_setting=f"reeval_{reeval:g}")

    def setting_names(self) -> list[str]:
        return [f"reeval_{p:g}" for p in self.reevaluate] + list(self.variants)

    def settings(self) -> list[tuple[str, float, Params]]:
        """(name, re-evaluation probability, parameters) of every setting, in job order."""
        base = [(f"reeval_{p:g}", float(p), self) for p in self.reevaluate]
        return base + [(n, float(self.variants[n]["reevaluate"]), self.variant(n))
                       for n in self.variants]

    def sizes(self) -> dict[str, int]:
        return dict(FULL) if self.preset == "full" else {"n_runs": self.n_runs,
                                                         "n_tests": self.n_tests}


def make_jobs(params: Params) -> list:
    return [job for _, job in setting_jobs(params)]


def setting_jobs(params: Params) -> list[tuple[str, Any]]:
    """(setting name, BoolnetJob) of every setting: the ``reevaluate`` ones, then the
    variants, each with its own seeds."""
    from pipeline.evaluation.boolnet_runs import BoolnetJob

    sizes = params.sizes()
    cells = [(p, b) for p in params.processes for b in params.biases
             for _ in range(sizes["n_runs"])]
    jobs = []
    order = params.setting_names()
    for v, (name, reeval, sp) in enumerate(params.settings()):
        v = order.index(sp.paired_with) if sp.paired_with else v  # another setting's seeds
        for c, part in enumerate(np.array_split(np.arange(len(cells)), sp.n_chunks)):
            if len(part):
                jobs.append((name, BoolnetJob(
                    seed=sp.seed * 1000 + 500 + v * 100 + c,
                    processes=tuple(cells[i][0] for i in part),
                    biases=tuple(float(cells[i][1]) for i in part), reevaluate=float(reeval),
                    n_nodes=sp.n_nodes, n_tests=sizes["n_tests"],
                    test_steps=sp.test_steps, noise=sp.noise, arena=sp.arena,
                    generalisation_arena=sp.generalisation_arena,
                    remeasure_tests=sp.remeasure_tests, behaviour=True,
                    block=sp.block, speed=sp.speed, saturate=sp.saturate,
                    unscored_steps=sp.unscored_steps
                    + (sp.recovery_steps if reeval > 0 else 0),
                    rerun_winner=sp.rerun_winner,
                    collision=sp.collision, friction=sp.friction,
                    combine=sp.combine,
                    fitness_lag=sp.fitness_lag, zero_state=sp.zero_state,
                    confirm=sp.confirm, restart_after=sp.restart_after,
                    archive=sp.archive, archive_min_evals=sp.archive_min_evals,
                    archive_every=sp.archive_every, archive_tests=sp.archive_tests,
                    fallback=sp.fallback, remeasure_random=sp.remeasure_random,
                    archive_min_judged=sp.archive_min_judged,
                    race_tests=sp.race_tests, race_top=sp.race_top, race_trial=sp.race_trial,
                    reset_after=sp.reset_after, reset_below=sp.reset_below,
                    within_budget=sp.within_budget,
                    # the recovery period is adaptation's; the re-measurement is the same
                    # for every variant
                    remeasure_unscored=sp.unscored_steps)))
    return jobs


def _compact(robot: dict) -> dict:
    """A run's record without its per-test lists (1,200 of them at full size)."""
    fit, champ = robot["fitness"], robot["champion_fitness"]
    archive = {k: robot[k] for k in ARCHIVE_KEYS if k in robot}
    return {"process": robot["process"], "bias": robot["bias"],
            "reevaluate": robot["reevaluate"], "setting": robot.get("setting"),
            "recorded": robot.get("recorded_reported", champ[-1]), **archive,
            "best": max(fit),
            "final": fit[-1], "remeasured": robot["remeasured"],
            "remeasured_spread": robot.get("remeasured_spread"),
            "generalisation": robot["generalisation"], "n_accepted": robot["n_accepted"],
            "n_reevaluated": robot["n_reevaluated"],
            # The champion's record every tenth test, for the record-vs-time plot.
            "champion_every_10": champ[9::10], "behaviour": robot.get("behaviour")}


#: A run's archive values (variants with an archive): the last champion re-measured on the
#: same fresh tests, the reported champion's record, its archive score, the fall-backs made
#: and the judge's extra robot-tests; and (``remeasure_random``) the reported champion
#: re-measured from random start poses; with a race, the reported entry's race mean, the
#: race's robot-tests and entries; the resets; the run's robot-tests in all.
ARCHIVE_KEYS = ("remeasured_last", "recorded_reported", "archive_score", "n_fallbacks",
                "judged_tests", "remeasured_random", "race_score", "race_tests", "n_raced",
                "n_resets", "robot_tests")


def _archive_summary(rows: list[dict]) -> dict:
    """What an archive changed: the last champion's re-measured fitness beside the reported
    one (the same runs and fresh tests), fall-backs and extra robot-tests per run."""
    from pipeline.evaluation.boolnet_summary import _stats

    out = {}
    if rows and "remeasured_random" in rows[0]:  # from random start poses
        out["remeasured_random"] = _stats([r["remeasured_random"] for r in rows])
    if not rows or "remeasured_last" not in rows[0]:
        return out
    if "race_score" in rows[0]:  # the final race
        out |= {"race_score_median": _median([r.get("race_score") for r in rows]),
                "race_tests_max": int(max(r["race_tests"] for r in rows)),
                "n_raced_median": float(np.median([r["n_raced"] for r in rows]))}
    if "n_resets" in rows[0]:
        out |= {"n_resets_median": float(np.median([r["n_resets"] for r in rows])),
                "runs_reset": float(np.mean([r["n_resets"] > 0 for r in rows]))}
    if "robot_tests" in rows[0]:  # the budget: search + judge + race, the largest run
        out["robot_tests_max"] = int(max(r["robot_tests"] for r in rows))
    return {**out, "remeasured_last": _stats([r["remeasured_last"] for r in rows]),
            "archive_score_median": _median([r.get("archive_score") for r in rows]),
            "n_fallbacks_median": float(np.median([r["n_fallbacks"] for r in rows])),
            "judged_tests_per_run": int(rows[0].get("judged_tests") or 0)}


def _median(values: list) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.median(present)) if present else None


def run(inputs: dict, params: Params) -> dict:
    from pipeline.evaluation.boolnet_runs import run_job
    from pipeline.evaluation.boolnet_summary import summarise

    named = setting_jobs(params)
    results, _ = run_jobs(run_job, [job for _, job in named], params.scheduler,
                          params.n_workers)
    from pipeline.evaluation.boolnet_behaviour import kind_shares

    robots, by_variant = [], {name: [] for name in params.variants}
    for (name, _), res in zip(named, results, strict=True):
        for r in res["robots"]:
            r["setting"] = name
            by_variant.get(name, robots).append(r)
    summary = summarise(robots)
    summary["behaviour"] = {  # what the champions do on one more fresh test, per setting
        f"reeval_{p:g}": kind_shares([r["behaviour"]["kind"] for r in robots
                                      if r["reevaluate"] == p]) for p in params.reevaluate}
    summary["remeasured_spread_median"] = {  # None unless ≥ 2 fresh tests per champion
        f"reeval_{p:g}": _median([r.get("remeasured_spread") for r in robots
                                  if r["reevaluate"] == p]) for p in params.reevaluate}
    summary["variants"] = {
        name: {**summarise(rows)["headline"][f"reeval_{rows[0]['reevaluate']:g}"],
               "settings": dict(params.variants[name]), "n_runs": len(rows),
               "n_accepted_median": float(np.median([r["n_accepted"] for r in rows])),
               "remeasured_spread_median": _median([r.get("remeasured_spread")
                                                    for r in rows]),
               "behaviour": kind_shares([r["behaviour"]["kind"] for r in rows]),
               **_archive_summary(rows)}
        for name, rows in by_variant.items()}
    for key, h in {**summary["headline"], **summary["variants"]}.items():
        log.info("boolnet_reeval: %s median recorded %.3f (≥ 0.7: %.0f %%), re-measured %.3f "
                 "(≥ 0.7: %.0f %%)", key, h["recorded"]["median"],
                 100 * h["recorded"]["frac_ge_0_7"], h["remeasured"]["median"],
                 100 * h["remeasured"]["frac_ge_0_7"])
    robots += [r for rows in by_variant.values() for r in rows]
    if params.ceiling_robots > 0:
        from pipeline.evaluation.boolnet_ceiling import ceiling

        goal = [job for name, job in named if name == params.goal_setting] or [named[0][1]]
        summary["ceiling"] = ceiling(goal[0], n_robots=params.ceiling_robots,
                                     n_tests=params.remeasure_tests, seed=params.seed)
        log.info("boolnet_reeval: a reactive avoider (span %d) re-measures %.3f (best test "
                 "%.3f)", summary["ceiling"]["best_span"], summary["ceiling"]["median_mean"],
                 summary["ceiling"]["best_test"])
    if params.table_generations > 0:
        summary["table_ceiling"] = table_ceiling(params, named)
    return {"boolnet_reeval": {"preset": params.preset, **params.sizes(),
                               "n_nodes": params.n_nodes, "test_steps": params.test_steps,
                               "remeasure_tests": params.remeasure_tests,
                               "noise": params.noise, "processes": list(params.processes),
                               "arena": params.arena, "block": params.block,
                               "speed": params.speed, "saturate": params.saturate,
                               "rerun_winner": params.rerun_winner,
                               "collision": params.collision,
                               "recovery_steps": params.recovery_steps,
                               "friction": params.friction, "combine": params.combine,
                               "fitness_lag": params.fitness_lag,
                               "zero_state": params.zero_state,
                               "goal_setting": params.goal_setting,
                               "biases": list(params.biases), "summary": summary,
                               "robots": [_compact(r) for r in robots]}}


def goal_job(params: Params, named: list | None = None) -> Any:
    """The BoolnetJob of the goal setting (its coupling, arena and re-measurement)."""
    named = setting_jobs(params) if named is None else named
    return ([job for name, job in named if name == params.goal_setting] or [named[0][1]])[0]


def table_ceiling(params: Params, named: list | None = None) -> dict:
    """The best lookup-table controllers on the goal setting, re-measured like the
    champions (``remeasure_tests`` fresh tests)."""
    from pipeline.evaluation.boolnet_table_search import LINES, search

    job = dataclasses.replace(goal_job(params, named), block=params.table_block)
    out = search(job, robots_per_line=params.table_robots // len(LINES),
                 generations=params.table_generations, n_tests=params.remeasure_tests,
                 seed=params.seed)
    log.info("boolnet_reeval: best lookup table (%s, %d robot-tests) re-measures %.3f "
             "(best test %.3f)", out["best_line"], out["robot_tests"], out["median_mean"],
             out["best_test"])
    return out


STAGE = Stage(
    name="boolnet_reeval",
    run=run,
    inputs=(),
    outputs=("boolnet_reeval",),
    params_type=Params,
    description="Champion re-evaluation protocol (N = 100, p = 0.79): recorded vs re-measured",
)
