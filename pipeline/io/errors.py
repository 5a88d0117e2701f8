"""The error type of a log the pipeline cannot use as given (the CLI's exit code 4, bad input).

Readers raise a subclass naming the file and the place (line, byte offset, record, topic), so a
user can act on it; a stage failure (exit 1) is kept for faults of the pipeline itself.
"""

from __future__ import annotations


class BadLogError(ValueError):
    """A log that cannot be read or imported as given; the message names the file."""


class EmptyImportError(BadLogError):
    """An import that would write nothing of what the log carries (no output is left)."""
