"""Model parameters are declared with the model (type, range or choices) and checked like every other input."""

from __future__ import annotations

import math

import pytest

from fem_band.core.errors import InputError
from fem_band.physics.models import EnskogModel, UltraDenseModel, get_model, model_names, model_params
from fem_band.physics.uniform import beta_d, critical_densities


def test_every_registered_enskog_and_ultra_dense_model_declares_its_parameters() -> None:
    for name in model_names():
        m = get_model(name)
        if not isinstance(m, EnskogModel | UltraDenseModel):
            continue  # a user model registered by another test declares none
        spec = model_params(name)
        assert spec, name
        for p in spec.values():
            # each default is an allowed value of its own declaration
            assert p.coerce(getattr(m, p.name)) == getattr(m, p.name)
            assert p.meaning and p.allowed()


def test_booleans_from_text_are_not_truthy_strings() -> None:
    # the defect: "false" was read as True, silently turning A into B^p
    assert get_model("A", pressure_global="false").pressure_global is False
    assert get_model("A", pressure_global="False").f1(0.5, 0.9) == get_model("A").f1(0.5, 0.9)
    assert get_model("A", pressure_global="true").f1(0.5, 0.9) == get_model("Bp").f1(0.5, 0.9)
    assert get_model("A_q", viscosity_q="none").viscosity_q is None
    assert get_model("A", c_mu="0.05").c_mu == 0.05


@pytest.mark.parametrize(
    "model,params,name,allowed",
    [
        ("E", {"chi": "losret"}, "chi", "henderson, losert"),
        ("C", {"c_mu": "nan"}, "c_mu", "[0, 10]"),
        ("C", {"c_mu": -1.0}, "c_mu", "[0, 10]"),
        ("C", {"c_mu": math.inf}, "c_mu", "[0, 10]"),
        ("A", {"pressure_global": "maybe"}, "pressure_global", "true or false"),
        ("A", {"pressure_global": 1.0}, "pressure_global", "true or false"),
        ("A", {"nu_max": "0"}, "nu_max", "(0, 1]"),
        ("A", {"regime": "thin"}, "regime", "full, dilute, dense"),
        ("A_q", {"viscosity_q": "x"}, "viscosity_q", "(0, 10) or none"),
        ("A", {"name": "x"}, "name", "known are regime, chi"),
        ("E", {"pressure_global": "true"}, "pressure_global", "known are chi, viscosity"),
    ],
)
def test_bad_parameters_are_refused_naming_what_is_allowed(
    model: str, params: dict[str, object], name: str, allowed: str
) -> None:
    with pytest.raises(InputError) as exc:
        get_model(model, **params)
    msg = str(exc.value)
    assert name in msg and allowed in msg, msg
    assert "\n" not in msg


def test_direct_construction_is_checked_too() -> None:
    with pytest.raises(InputError, match="c_mu"):
        EnskogModel(c_mu=float("nan"))
    with pytest.raises(InputError, match="chi"):
        EnskogModel(chi="losret")


def test_criterion_with_a_nan_parameter_no_longer_reports_no_critical_density() -> None:
    with pytest.raises(InputError, match="c_mu"):
        critical_densities(get_model("C", c_mu="nan"))


def test_public_closed_forms_validate_like_the_command_line() -> None:
    from fem_band.physics.uniform import neutral_gap

    with pytest.raises(InputError, match="nu = 2"):
        beta_d("A", 2.0, 0.9)  # was 0.276
    with pytest.raises(InputError, match="nu = -1"):
        beta_d("A", -1.0, 0.9)  # was -0.75
    with pytest.raises(InputError, match="e = "):
        beta_d("A", 0.5, 1.5)
    with pytest.raises(InputError, match="n = 1.5"):
        neutral_gap("A", 0.5, 0.9, n=1.5)
    assert float(beta_d("A", 0.5, 0.9)) == pytest.approx(0.26965, abs=1e-5)  # docs/physics.md §4: ≈ 0.26965
