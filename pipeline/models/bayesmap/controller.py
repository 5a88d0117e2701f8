"""BM_prox's closed-loop decision, one for every loop that drives with the map (issue 9).

At each decision (every dt: the prediction term means "the action held for dt") a behaviour

1. locates the nearest obstacle, P(L_t | p) — the reading's alone, or filtered,
   P(L_t | p_1..t), with the prior the map's prediction term carried through the action held
   (``filter_behaviours``, ``filter_mix``);
2. asks its question P(Rot | p, goal) — a wall follower, until a wall is first perceived
   (current Prox ≥ 1), the seeking question "drive on" instead (``seek``);
3. takes the action on the answer: drawn from it (the published rule), or, for a behaviour of
   ``argmax_min_prox`` with the current Prox at least its value, the most probable one, answers
   within ``argmax_tie`` of the best keeping the held action (``inversion.decide``).

The settings (:class:`DecisionSettings`) travel with the map (``BMProx.decision``, in its JSON):
stage bayes_maps judges the behaviours with them and every stage that loads the exported map
drives the same way. The default settings are the loop every consumer ran before issue 9's
controller: drawn, unfiltered, the seeking phase on. Nothing here imports the simulator: a loop
reads the sensors, calls :meth:`Controller.decide` (or :meth:`Controller.locate` then
:meth:`Controller.act`) every dt, and applies :attr:`Controller.action` in between.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Self

import numpy as np

from pipeline.models.bayesmap.inversion import decide

#: The behaviours a setting may name (prox_map.BEHAVIOURS; not imported: prox_map imports this).
_KNOWN = ("ball_pushing", "wall_left", "wall_right", "avoidance")


@dataclass(frozen=True)
class DecisionSettings:
    """How a behaviour decides; the defaults are the loop before the controller (drawn,
    unfiltered, the wall followers seeking until a wall is perceived)."""

    filter_behaviours: tuple[str, ...] = ()     # the behaviours whose location is filtered
    filter_mix: float = 0.02                    # uniform share mixed into each predicted prior
    seek: bool = True                           # the wall followers' seeking phase
    #: {behaviour: the current Prox from which it takes the argmax}; a behaviour not named
    #: draws its action everywhere.
    argmax_min_prox: dict[str, int] = field(default_factory=dict)
    argmax_tie: float = 0.0                     # answers within this of the best tie

    def __post_init__(self) -> None:
        object.__setattr__(self, "filter_behaviours", tuple(self.filter_behaviours))
        object.__setattr__(self, "argmax_min_prox", dict(self.argmax_min_prox))
        unknown = (set(self.filter_behaviours) | set(self.argmax_min_prox)) - set(_KNOWN)
        if unknown:
            raise ValueError(f"decision settings: unknown behaviours {sorted(unknown)}; known: "
                             f"{', '.join(_KNOWN)}")
        if any(m not in (0, 1, 2) for m in self.argmax_min_prox.values()):
            raise ValueError(f"argmax_min_prox values must be 0, 1 or 2, got "
                             f"{self.argmax_min_prox}")
        if not 0.0 <= self.argmax_tie < 1.0:
            raise ValueError(f"argmax_tie must lie in [0, 1), got {self.argmax_tie}")
        if not 0.0 < self.filter_mix <= 1.0:
            raise ValueError(f"filter_mix must lie in (0, 1], got {self.filter_mix}")

    def rule(self, behaviour: str, prox: int) -> str:
        """"argmax" or "draw" for ``behaviour`` at current Prox ``prox``."""
        min_prox = self.argmax_min_prox.get(behaviour)
        return "argmax" if min_prox is not None and prox >= min_prox else "draw"

    def to_dict(self) -> dict[str, Any]:
        return {"filter_behaviours": list(self.filter_behaviours), "filter_mix": self.filter_mix,
                "seek": self.seek, "argmax_min_prox": dict(self.argmax_min_prox),
                "argmax_tie": self.argmax_tie}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Self:
        """From :meth:`to_dict`'s output; a key it lacks takes the default (the published
        loop's), so a map written before a setting existed still loads."""
        base = cls()
        return cls(tuple(d.get("filter_behaviours", base.filter_behaviours)),
                   float(d.get("filter_mix", base.filter_mix)), bool(d.get("seek", base.seek)),
                   {k: int(v) for k, v in d.get("argmax_min_prox", {}).items()},
                   float(d.get("argmax_tie", base.argmax_tie)))


#: The loop before the controller (and the published one): drawn, unfiltered.
PUBLISHED = DecisionSettings()


def hold_steps(map_dt: float, control_dt: float) -> int:
    """Control steps an action is held: the map's dt (at least one step)."""
    return max(1, round(map_dt / control_dt))


class Controller:
    """One behaviour of a BM_prox map (``bm``: ``location_posterior``, ``current_prox``,
    ``action_distribution``, ``predict_location``, ``decision``) deciding in closed loop, its
    draws from ``rng``. ``behaviour`` may be changed between decisions (BM_arena switches
    follower); the seeking phase, the held action and the filter's prior carry over."""

    def __init__(self, bm: Any, behaviour: str, rng: np.random.Generator,
                 settings: DecisionSettings | None = None) -> None:
        self.bm, self.behaviour, self.rng = bm, behaviour, rng
        self.settings = bm.decision if settings is None else settings
        self.found = not self.settings.seek      # a wall perceived: the seeking phase over
        self.action = 1                          # Rot + 1, held between decisions
        self.probability = 1.0 / 3.0             # the answer's probability of that action
        self.prior: np.ndarray | None = None     # the filter's P(L_t) (None: unfiltered)
        self.posterior: np.ndarray | None = None
        self.prox = 0
        self.answer: np.ndarray | None = None

    def place(self, prior: np.ndarray) -> None:
        """The robot placed by hand beside a wall (the recognition runs): the location starts
        from the placement's prior P(L_0) (``placement_prior``), and a wall follower starts
        following, not seeking: it knows a wall is there even where the first readings, at
        the edge of the sensors' reach, see nothing."""
        self.prior = np.asarray(prior, dtype=np.float64)
        self.found = True

    def locate(self, readings: np.ndarray) -> np.ndarray:
        """P(L_t | p) (filtered when a prior is carried); ends the seeking phase for good once
        a wall is perceived (a wall lost at a corner is turned round by the follower's goal,
        not driven away from)."""
        self.posterior = self.bm.location_posterior(self.behaviour, readings, self.prior)
        self.prox = self.bm.current_prox(self.posterior)
        self.found = self.found or self.prox > 0
        return self.posterior

    def act(self) -> int:
        """The behaviour's answer on the last location and the action taken on it."""
        p = self.bm.action_distribution(self.behaviour, self.posterior, seek=not self.found)
        rule = self.settings.rule(self.behaviour, self.prox)
        self.take(decide(p, self.rng, rule, self.action, self.settings.argmax_tie), p)
        return self.action

    def decide(self, readings: np.ndarray) -> int:
        """One decision: :meth:`locate` then :meth:`act`; the action to hold for dt."""
        self.locate(readings)
        return self.act()

    def take(self, action: int, answer: np.ndarray | None = None) -> None:
        """Hold ``action`` (chosen here, or by another map: BM_light's phototaxis) for dt; the
        filter's next prior carries the location through it."""
        self.action, self.answer = int(action), answer
        self.probability = float(answer[action]) if answer is not None else float("nan")
        self.prior = (self.bm.predict_location(self.posterior, self.action,
                                               self.settings.filter_mix)
                      if self.behaviour in self.settings.filter_behaviours else None)


def placement_prior(behaviour: str, mix: float, n_dir: int = 12, n_prox: int = 3) -> np.ndarray:
    """(L,) P(L_0) of a wall follower placed parallel to a wall on its side at the follower's
    distance: the wall abeam (Dir -3 for ``wall_left``, +3 for ``wall_right``, one bin either
    side for the placement's heading) at Prox 0 or 1 (the target distance is at the edge of
    the sensors' reach), mixed with a uniform share ``mix`` so that readings saying otherwise
    still win. Location index: (Dir + 5) * n_prox + Prox, as in prox_map."""
    if behaviour not in ("wall_left", "wall_right"):
        raise ValueError(f"placement_prior: a wall follower, got {behaviour!r}")
    if not 0.0 < mix <= 1.0:
        raise ValueError(f"placement_prior: mix must lie in (0, 1], got {mix}")
    sign = -1 if behaviour == "wall_left" else 1
    placed = np.zeros((n_dir, n_prox))
    for d in (2, 3, 4):
        placed[sign * d + 5, 0:2] = 1.0
    placed /= placed.sum()
    return ((1.0 - mix) * placed + mix / placed.size).ravel()


#: A consumer stage's ``prox_loop``: "model", the loop the map carries (bayes_maps' own);
#: "published", the loop before the controller (the published cells goal of wall following,
#: drawn, unfiltered).
PROX_LOOPS = ("model", "published")


def with_loop(bm: Any, loop: str, seek: bool = True) -> Any:
    """The map ``bm`` driving with ``loop`` (``PROX_LOOPS``): itself, or a copy with the
    published wall goal and decision, with or without the seeking phase (``seek``: the loops
    before the controller differed there: the recognition runs, which start beside the board,
    had none; BM_arena's and bayes_maps' had one)."""
    import dataclasses

    if loop not in PROX_LOOPS:
        raise ValueError(f"unknown prox_loop {loop!r}; known: {', '.join(PROX_LOOPS)}")
    if loop == "model":
        return bm
    return dataclasses.replace(bm, wall_goal="cells",
                               decision=dataclasses.replace(PUBLISHED, seek=seek))
