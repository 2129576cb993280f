"""One conversion of results to JSON-able values, for every JSON the product writes."""

from __future__ import annotations

import math
from typing import Any


def json_safe(v: Any) -> Any:
    """Python containers and numbers only: numpy scalars and arrays become Python
    values and lists, dict keys strings, NaN and ±inf None (JSON has no such
    numbers), complex numbers {"real", "imag"}."""
    if isinstance(v, dict):
        return {str(k): json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if hasattr(v, "tolist") and not isinstance(v, (str, bytes)):  # numpy arrays and scalars
        return json_safe(v.tolist())
    if isinstance(v, bool) or v is None or isinstance(v, (str, int)):
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, complex):
        return {"real": json_safe(v.real), "imag": json_safe(v.imag)}
    return v


__all__ = ["json_safe"]
