"""The two types every family page module uses (apart from the registry, to avoid a cycle)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

#: A headline number: a float or int, or None when not measured (never 0 for "unknown").
Number = float | int | None


@dataclass(frozen=True)
class FamilyPage:
    """What one family contributes to the site: HTML fragments, figures and numbers."""

    headline: str  # shown first on the family page, below its targets rows
    details: Mapping[str, str] = field(default_factory=dict)  # title -> HTML, each folded
    metrics: Mapping[str, Number] = field(default_factory=dict)  # key -> headline number
    figures: Mapping[str, bytes] = field(default_factory=dict)  # name -> PNG, in figures/
    intro: str = ""  # a sentence or two above everything: what data, which study


@dataclass(frozen=True)
class Family:
    name: str  # key under metrics.json "families", the page's file name, targets.toml table
    title: str
    inputs: tuple[str, ...]
    build: Callable[[Mapping[str, Any]], FamilyPage]
