"""Constitutive library of docs/physics.md §3, written once for numpy and for UFL.

Every model supplies the five dimensionless functions of docs/physics.md §2,

    p = f1(nu) T,  mu = f2(nu) sqrt(T)/H,  zeta = f3(nu) sqrt(T)/H,
    kappa = f4(nu) sqrt(T)/H,  D = H f5(nu, e) T^(3/2),

as methods ``f1(nu, e, xp)`` ... ``f5(nu, e, xp)``. ``xp`` is a small math
backend (:data:`NUMPY` or :data:`UFL`) with ``exp``, ``sqrt`` and ``piecewise``;
arithmetic operators and ``**`` are shared by numpy arrays and UFL
expressions, so the same code builds both. The numpy backend accepts complex
arrays: derivatives in ν are taken by the complex step, exact to rounding
(:func:`dnu`).

Adding a model (no solver code is touched)::

    from fem_band.physics.models import Model
    from fem_band.physics.models import register
    from fem_band.physics.models import chi_henderson
    from fem_band.physics.models import NU_M

    @register("mine")
    class Mine(Model):
        nu_limit = NU_M
        def f1(self, nu, e, xp): return nu + 2 * nu**2 * chi_henderson(nu)
        ...                         # f2, f3, f4, f5 likewise

    get_model("mine")  # now selectable by name, also from the CLI

or pass an instance of the subclass directly to any solver.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from fem_band.core.errors import InputError, check_range

# ---------------------------------------------------------------- constants
NU_M = math.pi / (2.0 * math.sqrt(3.0))  #: maximum (hexagonal) packing of disks
NU_F = 0.7  #: freezing density
M0 = 0.012  #: width of the merging function
NU_MU = 0.71  #: density at which the viscosity of models C, D diverges
NU_R = 0.82  #: random close packing
#: Smallest mean density accepted for uniform shear (every route): below it the
#: base temperature T0 ~ 1/(nu^2 H^2) and the scaled dispersion coefficients
#: (~1/nu^2 and beyond) leave double precision's useful range (nu = 1e-30 gave
#: garbage in route 1 and NaN pencils in routes 2 and 3).
NU_MIN = 1e-6
SQRT_PI = math.sqrt(math.pi)


# ----------------------------------------------------------------- backends
class NumpyBackend:
    """numpy math for real or complex arrays (complex for complex-step derivatives)."""

    name = "numpy"
    exp = staticmethod(np.exp)
    sqrt = staticmethod(np.sqrt)

    @staticmethod
    def piecewise(x: Any, x0: float, below: Any, above: Any) -> Any:
        """``below`` where Re x <= x0, else ``above``."""
        return np.where(np.real(x) <= x0, below, above)


class UFLBackend:
    """UFL math: the same formulas become UFL expressions for the weak forms."""

    name = "ufl"

    @staticmethod
    def exp(x: Any) -> Any:
        import ufl

        return ufl.exp(x)

    @staticmethod
    def sqrt(x: Any) -> Any:
        import ufl

        return ufl.sqrt(x)

    @staticmethod
    def piecewise(x: Any, x0: float, below: Any, above: Any) -> Any:
        import ufl

        return ufl.conditional(ufl.le(x, x0), below, above)


NUMPY = NumpyBackend()
UFL = UFLBackend()

# ------------------------------------------------- radial distribution functions


def chi_henderson(nu: Any, nu_max: float = NU_M) -> Any:
    """Henderson's contact value (2.12): (1 - 7ν/16)/(1 - ν/ν_max)²."""
    return (1.0 - 7.0 * nu / 16.0) / (1.0 - nu / nu_max) ** 2


def chi4(nu: Any) -> Any:
    """χ4(ν) = (1 − 7ν/16)/(1 − ν)² − ν³/(128 (1 − ν)⁴)."""
    return (1.0 - 7.0 * nu / 16.0) / (1.0 - nu) ** 2 - nu**3 / (128.0 * (1.0 - nu) ** 4)


def merging(nu: Any, xp: Any = NUMPY) -> Any:
    """Merging function m(ν) = 1/(1 + exp(−(ν − ν_f)/m0))."""
    return 1.0 / (1.0 + xp.exp(-(nu - NU_F) / M0))


def h3(x: Any) -> Any:
    """h3(x) = 1 − 0.04 x + 3.25 x³."""
    return 1.0 - 0.04 * x + 3.25 * x**3


def _dense_branch(nu: Any) -> Any:
    return h3(NU_M - nu) / (nu * (1.0 - nu / NU_M)) - 1.0 / (2.0 * nu)


def chi_pressure_global(nu: Any, xp: Any = NUMPY) -> Any:
    """χ^p of the global equation of state (2.20)."""
    c = chi4(nu)
    return c + merging(nu, xp) * (_dense_branch(nu) - c)


def chi_conductivity_global(nu: Any, xp: Any = NUMPY) -> Any:
    """χ^κ of the global thermal conductivity (2.22), built on χ1 = χ(ν; 1)."""
    c = chi_henderson(nu, 1.0)
    return c + merging(nu, xp) * (_dense_branch(nu) - c)


def chi_torquato(nu: Any, xp: Any = NUMPY) -> Any:
    """Torquato's contact value (5.6), diverging at random close packing ν_r."""
    below = (1.0 - 0.436 * nu) / (1.0 - nu) ** 2
    above = (1.0 - 0.436 * nu) / (1.0 - NU_F) ** 2 * (1.0 - NU_F / NU_R) / (1.0 - nu / NU_R)
    return xp.piecewise(nu, NU_F, below, above)


# ------------------------------------------------------------- parameters
_TRUE = ("true", "yes", "on", "1")
_FALSE = ("false", "no", "off", "0")


@dataclass(frozen=True)
class Param:
    """A model parameter declared with the model: type, allowed values, meaning.

    ``kind``: "float" (finite, in ``lo``..``hi``; ``lo_open``/``hi_open`` say
    whether the ends are excluded), "bool" (true/false, yes/no, on/off, 1/0) or
    "choice" (one of ``choices``). ``optional``: None (or "none") is allowed
    and means "off". :meth:`coerce` turns a command-line string or a Python
    value into the typed value or raises InputError naming the parameter and
    what it allows, so that ``--param`` and the API are checked alike.
    """

    name: str
    kind: str
    meaning: str
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    optional: bool = False

    def allowed(self) -> str:
        """The allowed values in words, e.g. "a number in (0, 1]" or "one of: true, false"."""
        if self.kind == "bool":
            text = "true or false"
        elif self.kind == "choice":
            text = "one of: " + ", ".join(self.choices)
        else:
            lb, rb = ("(" if self.lo_open else "["), (")" if self.hi_open else "]")
            text = f"a number in {lb}{self.lo:g}, {self.hi:g}{rb}"
        return text + (" or none" if self.optional else "")

    def coerce(self, value: Any, where: str = "") -> Any:
        """The typed value of ``value`` (str from the command line, or a Python value)."""
        suffix = f" {where}" if where else ""

        def bad(why: str) -> InputError:
            return InputError(f"{self.name} = {value} {why}; allowed: {self.allowed()}{suffix}")

        if value is None or (isinstance(value, str) and value.strip().lower() == "none"):
            if self.optional:
                return None
            raise bad("is not set")
        if self.kind == "bool":
            if isinstance(value, bool | np.bool_):
                return bool(value)
            if isinstance(value, str) and value.strip().lower() in _TRUE + _FALSE:
                return value.strip().lower() in _TRUE
            raise bad("is not a boolean")
        if self.kind == "choice":
            if isinstance(value, str) and value.strip() in self.choices:
                return value.strip()
            raise bad("is not allowed")
        if isinstance(value, bool | np.bool_):
            raise bad("is not a number")
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise bad("is not a number") from None
        ok = math.isfinite(x)
        ok = ok and (x > self.lo if self.lo_open else x >= self.lo)
        ok = ok and (x < self.hi if self.hi_open else x <= self.hi)
        if not ok:
            raise bad("is outside the allowed range")
        return x


def _params(*ps: Param) -> dict[str, Param]:
    return {p.name: p for p in ps}


def validate_params(model: Any) -> None:
    """Check (and normalise) every declared parameter of a frozen-dataclass model in place."""
    for p in getattr(model, "PARAMS", {}).values():
        object.__setattr__(model, p.name, p.coerce(getattr(model, p.name), f"(model {model.name})"))


_REGIMES = ("full", "dilute", "dense")


# -------------------------------------------------------------------- models
class Model:
    """A constitutive model: the five functions of docs/physics.md §2.

    Subclasses define ``f1``..``f5`` with signature ``(nu, e, xp)`` and the
    class attribute (or property) ``nu_limit``: uniform shear exists for
    0 < ν < nu_limit. ``name`` is set by :func:`register` or by the subclass.
    """

    name: str = "unnamed"
    nu_limit: float = NU_M
    #: the parameters a user may set (``get_model(name, **params)``, ``--param``),
    #: each with its type and allowed values; empty for a model with none
    PARAMS: ClassVar[dict[str, Param]] = {}

    def f1(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:  # pressure
        raise NotImplementedError

    def f2(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:  # shear viscosity
        raise NotImplementedError

    def f3(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:  # bulk viscosity
        raise NotImplementedError

    def f4(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:  # conductivity
        raise NotImplementedError

    def f5(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:  # dissipation
        raise NotImplementedError

    # ---- conveniences shared by every model
    def coefficients(self, nu: Any, e: Any, xp: Any = NUMPY) -> tuple[Any, Any, Any, Any, Any]:
        """(f1, f2, f3, f4, f5) at ν."""
        return (self.f1(nu, e, xp), self.f2(nu, e, xp), self.f3(nu, e, xp), self.f4(nu, e, xp), self.f5(nu, e, xp))

    def check_nu(self, nu: Any) -> float:
        """ν as a float, or InputError naming the model's allowed range."""
        return check_range("nu", nu, NU_MIN, self.nu_limit, lo_open=False, where=f"of model {self.name}")


def _check_e(e: Any) -> float:
    return check_range("e", e, 0.0, 1.0)


@dataclass(frozen=True)
class EnskogModel(Model):
    """Enskog-type model A and its variants B^p, B^κ, B, C, D (docs/physics.md §3).

    ``regime``: "full" (kinetic + collisional), "dilute" (χ → 1, kinetic only,
    suffix 0) or "dense" (collisional only, suffix d). The variants switch the
    pressure's contact value to χ^p (``pressure_global``), the conductivity's to
    χ^κ (``conductivity_global``), multiply the viscosity by
    1 + c_mu/(ν_μ − ν) (``viscosity_divergence``), use Torquato's χ
    (``chi="torquato"``), Henderson's χ with another ν_max, or give the
    viscosity its own χ^μ = (1 − 7ν/16)/(1 − ν/ν_m)^q (``viscosity_q``).
    """

    name: str = "A"
    regime: str = "full"
    chi: str = "henderson"
    nu_max: float = NU_M
    pressure_global: bool = False
    conductivity_global: bool = False
    viscosity_divergence: bool = False
    nu_mu: float = NU_MU
    c_mu: float = 0.037
    viscosity_q: float | None = None

    PARAMS: ClassVar[dict[str, Param]] = _params(
        Param("regime", "choice", "full (kinetic + collisional), dilute (chi -> 1) or dense", choices=_REGIMES),
        Param(
            "chi", "choice", "contact value: Henderson's (2.12) or Torquato's (5.6)", choices=("henderson", "torquato")
        ),
        Param("nu_max", "float", "packing at which Henderson's chi diverges", lo=0.0, hi=1.0, lo_open=True),
        Param("pressure_global", "bool", "global equation of state chi^p for the pressure (B^p)"),
        Param("conductivity_global", "bool", "global chi^kappa for the conductivity (B^kappa)"),
        Param("viscosity_divergence", "bool", "viscosity times 1 + c_mu/(nu_mu - nu) (models C, D)"),
        Param("nu_mu", "float", "density at which that viscosity diverges", lo=0.0, hi=1.0, lo_open=True),
        Param("c_mu", "float", "strength of that divergence", lo=0.0, hi=10.0),
        Param(
            "viscosity_q",
            "float",
            "exponent q of the viscosity's chi^mu = (1-7nu/16)/(1-nu/nu_m)^q",
            lo=0.0,
            hi=10.0,
            lo_open=True,
            hi_open=True,
            optional=True,
        ),
    )

    def __post_init__(self) -> None:
        validate_params(self)

    # ---- ingredients
    @property
    def nu_limit(self) -> float:  # type: ignore[override]
        lim = NU_R if self.chi == "torquato" else self.nu_max
        if self.viscosity_divergence:
            lim = min(lim, self.nu_mu)
        return lim

    def _chi(self, nu: Any, xp: Any) -> Any:
        if self.regime == "dilute":
            return 1.0
        if self.chi == "torquato":
            return chi_torquato(nu, xp)
        return chi_henderson(nu, self.nu_max)

    def _kin(self) -> float:
        return 0.0 if self.regime == "dense" else 1.0

    def _col(self) -> float:
        return 0.0 if self.regime == "dilute" else 1.0

    # ---- the five functions
    def f1(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        if self.pressure_global and self.regime != "dilute":
            chi = chi_pressure_global(nu, xp)
        else:
            chi = self._chi(nu, xp)
        return self._kin() * nu + self._col() * 2.0 * nu**2 * chi

    def f2(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        if self.viscosity_q is not None and self.regime != "dilute":
            chi = (1.0 - 7.0 * nu / 16.0) / (1.0 - nu / NU_M) ** self.viscosity_q
        else:
            chi = self._chi(nu, xp)
        f = (
            self._kin() * (SQRT_PI / (8.0 * chi) + SQRT_PI / 4.0 * nu)
            + self._col() * SQRT_PI / 8.0 * (1.0 + 8.0 / math.pi) * nu**2 * chi
        )
        if self.viscosity_divergence:
            f = f * (1.0 + self.c_mu / (self.nu_mu - nu))
        return f

    def f3(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        chi = self._chi(nu, xp)
        return self._col() * 2.0 / SQRT_PI * nu**2 * chi + 0.0 * nu

    def f4(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        if self.conductivity_global and self.regime != "dilute":
            chi = chi_conductivity_global(nu, xp)
        else:
            chi = self._chi(nu, xp)
        return (
            self._kin() * (SQRT_PI / (2.0 * chi) + 1.5 * SQRT_PI * nu)
            + self._col() * SQRT_PI * (2.0 / math.pi + 9.0 / 8.0) * nu**2 * chi
        )

    def f5(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        chi = self._chi(nu, xp)
        return 4.0 / SQRT_PI * (1.0 - e**2) * nu**2 * chi


@dataclass(frozen=True)
class UltraDenseModel(Model):
    """Ultra-dense model E (5.7) and its relatives Khain–Meerson and Losert et al.

    Every ν² of the dense limit of A becomes ν_m²; only the contact values keep
    their ν-dependence. ``chi``: "henderson" (E, KM) or "losert" (1/(1 − ν/ν_r));
    ``viscosity``: "same" (E), "km" ((1 + c_mu/(ν_μ − ν)) χ, Khain–Meerson) or
    "losert" ((1 − ν/ν_r)^(−7/4)). ``f4_factor`` is the paper's 1/π + 9/8.
    """

    name: str = "E"
    chi: str = "henderson"
    viscosity: str = "same"
    nu_mu: float = NU_MU
    c_mu: float = 0.037
    f4_factor: float = 1.0 / math.pi + 9.0 / 8.0

    PARAMS: ClassVar[dict[str, Param]] = _params(
        Param(
            "chi", "choice", "contact value: Henderson's or Losert's 1/(1 - nu/nu_r)", choices=("henderson", "losert")
        ),
        Param(
            "viscosity",
            "choice",
            "viscosity's contact value: same as chi (E), km (Khain-Meerson) or losert",
            choices=("same", "km", "losert"),
        ),
        Param("nu_mu", "float", "density at which the km viscosity diverges", lo=0.0, hi=1.0, lo_open=True),
        Param("c_mu", "float", "strength of the km divergence", lo=0.0, hi=10.0),
        Param(
            "f4_factor", "float", "the conductivity's factor (the paper's 1/pi + 9/8)", lo=0.0, hi=10.0, lo_open=True
        ),
    )

    def __post_init__(self) -> None:
        validate_params(self)

    @property
    def nu_limit(self) -> float:  # type: ignore[override]
        lim = NU_R if self.chi == "losert" else NU_M
        if self.viscosity == "km":
            lim = min(lim, self.nu_mu)
        return lim

    def _chi(self, nu: Any) -> Any:
        if self.chi == "losert":
            return 1.0 / (1.0 - nu / NU_R)
        return chi_henderson(nu, NU_M)

    def f1(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        return 2.0 * NU_M**2 * self._chi(nu)

    def f2(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        if self.viscosity == "losert":
            chi = (1.0 - nu / NU_R) ** (-1.75)
        elif self.viscosity == "km":
            chi = (1.0 + self.c_mu / (self.nu_mu - nu)) * self._chi(nu)
        else:
            chi = self._chi(nu)
        return SQRT_PI / 8.0 * (1.0 + 8.0 / math.pi) * NU_M**2 * chi

    def f3(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        return 2.0 / SQRT_PI * NU_M**2 * self._chi(nu)

    def f4(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        return SQRT_PI * self.f4_factor * NU_M**2 * self._chi(nu)

    def f5(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        return 4.0 / SQRT_PI * (1.0 - e**2) * NU_M**2 * self._chi(nu)


@dataclass(frozen=True)
class FunctionModel(Model):
    """A model from five plain functions ``f(nu, e, xp)``: the quickest user model."""

    name: str = "user"
    functions: tuple[Callable[..., Any], ...] = field(default=())
    limit: float = NU_M

    def __post_init__(self) -> None:
        if len(self.functions) != 5:
            raise InputError("functions must hold f1, f2, f3, f4, f5")

    @property
    def nu_limit(self) -> float:  # type: ignore[override]
        return self.limit

    def f1(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        return self.functions[0](nu, e, xp)

    def f2(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        return self.functions[1](nu, e, xp)

    def f3(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        return self.functions[2](nu, e, xp)

    def f4(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        return self.functions[3](nu, e, xp)

    def f5(self, nu: Any, e: Any, xp: Any = NUMPY) -> Any:
        return self.functions[4](nu, e, xp)


# ------------------------------------------------------------------ registry
_REGISTRY: dict[str, tuple[Callable[..., Model], str]] = {}
#: declared parameters of each registered model (None: the factory declares none)
_PARAM_SPECS: dict[str, dict[str, Param] | None] = {}


def register(name: str, description: str = "") -> Callable[[Any], Any]:
    """Register a model factory (a Model subclass or any callable returning a
    Model) under ``name``; usable as a class decorator."""

    def deco(factory: Any) -> Any:
        doc = description or (factory.__doc__ or name).strip().splitlines()[0]

        def make(**params: Any) -> Model:
            m = factory(**params)
            if getattr(m, "name", "unnamed") in ("unnamed", "user") and not isinstance(m, EnskogModel):
                try:
                    object.__setattr__(m, "name", name)
                except AttributeError:
                    pass
            return m

        _REGISTRY[name] = (make, doc)
        spec = getattr(factory, "PARAMS", None)
        _PARAM_SPECS[name] = dict(spec) if isinstance(spec, dict) and spec else None
        return factory

    return deco


def _enskog(name: str, doc: str, **kw: Any) -> None:
    def factory(**params: Any) -> Model:
        return replace(EnskogModel(name=name, **kw), **params)

    _REGISTRY[name] = (factory, doc)
    _PARAM_SPECS[name] = EnskogModel.PARAMS


def _ultra(name: str, doc: str, **kw: Any) -> None:
    def factory(**params: Any) -> Model:
        return replace(UltraDenseModel(name=name, **kw), **params)

    _REGISTRY[name] = (factory, doc)
    _PARAM_SPECS[name] = UltraDenseModel.PARAMS


for _suffix, _regime, _what in (("", "full", ""), ("0", "dilute", ", dilute limit"), ("d", "dense", ", dense limit")):
    _enskog("A" + _suffix, f"standard Enskog-type model A{_what}", regime=_regime)
    if _regime == "dilute":
        continue
    _enskog(
        "Bp" + _suffix, f"B^p: global equation of state for the pressure{_what}", regime=_regime, pressure_global=True
    )
    _enskog("Bk" + _suffix, f"B^kappa: global thermal conductivity{_what}", regime=_regime, conductivity_global=True)
    _enskog(
        "B" + _suffix,
        f"B: B^p and B^kappa together{_what}",
        regime=_regime,
        pressure_global=True,
        conductivity_global=True,
    )
    _enskog("C" + _suffix, f"C: viscosity diverging at nu_mu = 0.71{_what}", regime=_regime, viscosity_divergence=True)
    _enskog(
        "D" + _suffix,
        f"D: B and C together{_what}",
        regime=_regime,
        pressure_global=True,
        conductivity_global=True,
        viscosity_divergence=True,
    )
_enskog("A_nur", "model A with nu_max = nu_r = 0.82 in chi", nu_max=NU_R)
_enskog("A_torquato", "model A with Torquato's chi (5.6)", chi="torquato")
_enskog("A_q", "model A with viscosity chi^mu = (1-7nu/16)/(1-nu/nu_m)^q, q = 2.25", viscosity_q=2.25)
_ultra("E", "ultra-dense model E (5.7)")
_ultra("KM", "Khain-Meerson: model E with a viscosity diverging at nu_mu", viscosity="km")
_ultra(
    "Losert",
    "Losert et al.: model E with chi = 1/(1-nu/nu_r), viscosity (1-nu/nu_r)^(-7/4)",
    chi="losert",
    viscosity="losert",
)


# -------------------------------------------- the two-lobe model of §5.1
@dataclass(frozen=True)
class GlobalChiModel(EnskogModel):
    """Model A with χ^p of (2.20) as the contact value of every coefficient (§5.1).

    The paper uses the global equation of state's χ^p not only in the pressure
    (model B^p) but in all five functions; its stability diagram then has two
    instability lobes, the neutral contour jumping at ν = ν_f where χ^p merges
    the fluid and the crystal branches. ``regime`` "full" or "dense" (the dense
    limit keeps the collisional terms only); the dilute limit is A0.
    """

    name: str = "A_chip"

    #: chi, nu_max and pressure_global would not act here (χ^p is every contact
    #: value), so they are not parameters of this model; the rest act as in model A.
    PARAMS: ClassVar[dict[str, Param]] = {
        k: v for k, v in EnskogModel.PARAMS.items() if k not in ("chi", "nu_max", "pressure_global")
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.regime == "dilute":
            raise InputError("regime = 'dilute' of the two-lobe model is model A0: use A0")

    def _chi(self, nu: Any, xp: Any) -> Any:
        return chi_pressure_global(nu, xp)


def _two_lobe(name: str, doc: str, regime: str) -> None:
    def factory(**params: Any) -> Model:
        return replace(GlobalChiModel(name=name, regime=regime), **params)

    register(name, doc)(factory)
    _PARAM_SPECS[name] = GlobalChiModel.PARAMS


_two_lobe("A_chip", "two-lobe model: chi^p (2.20) in every coefficient (section 5.1)", "full")
_two_lobe("A_chipd", "two-lobe model: chi^p (2.20) in every coefficient, dense limit", "dense")


def model_names() -> list[str]:
    """Names of every registered model."""
    return list(_REGISTRY)


def model_descriptions() -> dict[str, str]:
    return {k: v[1] for k, v in _REGISTRY.items()}


def model_params(name: str) -> dict[str, Param] | None:
    """The declared parameters of the registered model ``name`` (None if it declares none)."""
    if name not in _REGISTRY:
        raise InputError(f"model = {name!r} is not one of: {', '.join(_REGISTRY)}")
    return _PARAM_SPECS.get(name)


def get_model(name: str | Model, /, **params: Any) -> Model:
    """The model registered as ``name``, with parameters overridden (e.g.
    ``get_model("A", nu_max=0.82)``). A Model instance is returned as is.

    Parameters are checked against the model's declaration (:class:`Param`):
    an unknown name is refused listing the known ones, a value of the wrong
    type or outside its range is refused naming what is allowed; strings (from
    the command line) are converted, e.g. ``pressure_global="false"``."""
    if isinstance(name, Model):
        if params:
            raise InputError(f"parameters {sorted(params)} cannot be applied to a model instance")
        return name
    spec = model_params(name)
    if spec is not None:
        unknown = sorted(set(params) - set(spec))
        if unknown:
            raise InputError(f"param = {unknown[0]!r} is not a parameter of model {name}: known are {', '.join(spec)}")
        params = {k: spec[k].coerce(v, f"(model {name})") for k, v in params.items()}
    try:
        return _REGISTRY[name][0](**params)
    except TypeError as exc:
        raise InputError(f"param: model {name} does not accept these parameters ({exc})") from None


# ------------------------------------------------------------- derivatives
_CSTEP = 1e-30


def dnu(fun: Callable[[Any], Any], nu: Any) -> Any:
    """d fun/dν by the complex step: Im fun(ν + ih)/h, exact to rounding for
    real-analytic fun (no cancellation, unlike finite differences)."""
    nu = np.asarray(nu, dtype=float)
    return np.imag(fun(nu + 1j * _CSTEP)) / _CSTEP


def coefficients_and_derivatives(model: Model, nu: Any, e: float) -> tuple[np.ndarray, np.ndarray]:
    """Arrays f[i] = f_{i+1}(ν) and df[i] = f_{i+1}'(ν), i = 0..4, by one complex evaluation."""
    nu = np.asarray(nu, dtype=float)
    z = nu + 1j * _CSTEP
    vals = [np.asarray(g, dtype=complex) + 0j * z for g in model.coefficients(z, e, NUMPY)]
    f = np.array([np.real(v) for v in vals])
    df = np.array([np.imag(v) / _CSTEP for v in vals])
    return f, df


__all__ = [
    "M0",
    "NUMPY",
    "NU_F",
    "NU_M",
    "NU_MU",
    "NU_R",
    "UFL",
    "EnskogModel",
    "FunctionModel",
    "GlobalChiModel",
    "Model",
    "UltraDenseModel",
    "chi4",
    "chi_conductivity_global",
    "chi_henderson",
    "chi_pressure_global",
    "chi_torquato",
    "coefficients_and_derivatives",
    "dnu",
    "get_model",
    "h3",
    "merging",
    "model_descriptions",
    "model_names",
    "register",
    "_check_e",
]
