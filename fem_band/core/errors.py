"""Errors that the command line turns into one-line messages."""

from __future__ import annotations


class InputError(ValueError):
    """A parameter outside its allowed range; the CLI exits with status 2.

    The message names the parameter and its allowed range, e.g.
    ``"nu = 0.95 is outside the allowed range (0, 0.9069) of model A"``.
    """


class ConvergenceError(RuntimeError):
    """A solver did not converge; no number is returned in its place."""


def check_range(
    name: str, value: float, lo: float, hi: float, *, lo_open: bool = True, hi_open: bool = True, where: str = ""
) -> float:
    """Return ``value`` as a float if it lies in the interval, else raise InputError."""
    try:
        if isinstance(value, bool | str):
            raise TypeError
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {value!r} is not a number") from None
    ok_lo = x > lo if lo_open else x >= lo
    ok_hi = x < hi if hi_open else x <= hi
    if not (ok_lo and ok_hi) or x != x:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        suffix = f" {where}" if where else ""
        raise InputError(f"{name} = {value} is outside the allowed range {lb}{lo:g}, {hi:g}{rb}{suffix}")
    return x
