"""The report's family pages: one small module per model family, listed in ``FAMILIES``.

A family page is a function of the artifacts it reads that returns a ``FamilyPage``: HTML
fragments (the headline, shown first, and detail sections, each folded in ``<details>``), the
PNG figures those fragments show, and the family's headline numbers. The numbers go to
``metrics.json`` under ``families.<name>``; the rows of ``reports/targets.toml`` for that
family point at them by key, and the summary (``index.html``) shows them beside their goal and
published figure. The site layout (navigation bar, provenance footer) is added around it.

Adding a family (NARMAX of issue 7, closed-loop honesty of issue 11, ...) is one step here:

1. a module ``pipeline/viz/pages/<family>.py`` with
   ``INPUTS = ("artifact_name", ...)`` (names from params.toml [artifacts]) and
   ``def build(inputs: Mapping[str, Any]) -> FamilyPage`` (heavy libraries imported inside
   functions, figures through ``pipeline.viz.figures``);
2. one line in ``FAMILIES`` below, e.g.
   ``Family("narmax", "NARMAX and k-means regions", narmax.INPUTS, narmax.build),``.

The report stage's inputs are the union of the families' ``INPUTS``, so nothing else changes.
Targets rows already exist for the planned families (``reports/targets.toml``; they read
"not yet measured" until the family's numbers land). HTML in fragments refers to files by their
path from the site root (``figures/x.png``, ``closed_loop/y.png``): every page carries
``<base href>`` to the root, so the same fragment works on any page. Do not use in-page
``#anchor`` links (the base would turn them into links to the index).

A section handed over as ``(html, metrics)`` wraps as
``FamilyPage(headline=html, metrics=metrics)`` (or ``details={"title": html}``).
"""

from __future__ import annotations

from pipeline.viz.pages import (
    bayesmap,
    boolnet,
    closed_loop,
    danger,
    narmax,
    people,
    uci,
    wayfinding,
)
from pipeline.viz.pages.base import Family, FamilyPage, Number

__all__ = ["FAMILIES", "Family", "FamilyPage", "Number", "family_inputs"]

FAMILIES: tuple[Family, ...] = (
    Family("uci", "UCI wall following: Bayesian networks and k-NN", uci.INPUTS, uci.build),
    Family("danger", "Danger states from real laser logs", danger.INPUTS, danger.build),
    Family("closed_loop", "Closed and open loop", closed_loop.INPUTS, closed_loop.build),
    Family("narmax", "NARMAX and k-means regions", narmax.INPUTS, narmax.build),
    Family("boolnet", "Boolean-network controllers", boolnet.INPUTS, boolnet.build),
    Family("bayesmap", "Bayesian Maps", bayesmap.INPUTS, bayesmap.build),
    Family("people", "Wall followers among people: the safety layer", people.INPUTS,
           people.build),
    Family("wayfinding", "Wayfinding robot: planning, danger models, learned avoidance",
           wayfinding.INPUTS, wayfinding.build),
)


def family_inputs(families: tuple[Family, ...] = FAMILIES) -> tuple[str, ...]:
    """Every artifact the family pages read, in first-seen order."""
    return tuple(dict.fromkeys(name for f in families for name in f.inputs))
