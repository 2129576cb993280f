"""The one parser of ``--param KEY=VALUE`` (``eig``, ``band``, ``branch``, ``evolve``,
``criterion``, ``scene phase``): the same items give the same model, or the same
refusal, on every command."""

from __future__ import annotations

from typing import Any

from fem_band.core.errors import InputError

#: Model-parameter overrides in the order given: ((key, value), ...), hashable (a cache key part).
Params = tuple[tuple[str, Any], ...]


def parse_params(model: str, items: list[str] | None) -> Params:
    """``--param KEY=VALUE`` items for model ``model``, in the order given.

    A malformed item or a key given twice is refused (InputError, exit 2). For a
    model that declares its parameters, each value is converted and checked by
    its declaration (``pressure_global=1`` is True, ``c_mu=nan`` is refused, an
    unknown key is named with the known ones), so the result holds typed values;
    for a user model that declares none, numbers become floats and the rest stay
    text, for the model's own constructor to judge."""
    from fem_band.physics.models import model_params

    spec = model_params(model)
    out: dict[str, Any] = {}
    for item in items or []:
        k, sep, v = item.partition("=")
        k = k.strip()
        if not sep or not k:
            raise InputError(f"param = {item!r} is not of the form KEY=VALUE")
        if k in out:
            raise InputError(f"param = {k!r} is given more than once")
        if spec is None:
            out[k] = _number_or_text(v)
        elif k not in spec:
            raise InputError(f"param = {k!r} is not a parameter of model {model}: known are {', '.join(spec)}")
        else:
            out[k] = spec[k].coerce(v, f"(model {model})")
    return tuple(out.items())


def _number_or_text(v: str) -> Any:
    try:
        return float(v)
    except ValueError:
        return v


__all__ = ["Params", "parse_params"]
