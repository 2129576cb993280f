"""The one error of the checker: a step of the recipe or of the check failed."""

from __future__ import annotations


class CheckError(RuntimeError):
    """A step of the recipe or of the check failed."""
