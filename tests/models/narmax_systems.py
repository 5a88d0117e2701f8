"""Known polynomial systems shared by the NARMAX tests (generated, noise-free)."""

from __future__ import annotations

from pipeline.models.narmax.published import (  # noqa: F401  (re-exported for the tests)
    COLOUR_NAMES,
    COLOUR_TURNING,
    colour_turning_data,
    evaluate,
)


def monomials(model) -> list[tuple[tuple[str, int], ...]]:
    """A fitted model's terms as sorted tuples of (variable, lag), repeated by power."""
    return [tuple(sorted((f[0], f[1]) for f in model.factors(t) for _ in range(f[2])))
            for t in model.terms_]
