"""Sensor noise models, applied to the physical readings before they are encoded.

A spec is a comma-separated list ``name=value`` applied in order, for example
``"sonar_gauss=0.5,bearing_flip=0.1"``. With ``d`` a ray's distance in moves (before 1/d):

| name | value | formula |
|------|-------|---------|
| ``sonar_gauss`` | sigma, cells | ``d' = max(d + sigma * z, 0)``, z ~ N(0, 1) |
| ``sonar_mult`` | sigma | ``d' = d * exp(sigma * z)``, z ~ N(0, 1) (median d) |
| ``sonar_dropout`` | p | with probability p: ``d' = inf`` (nothing in range: reads 0) |
| ``sonar_echo`` | p | with probability p: ``d' = u * d``, u ~ U(0, 1) (a spurious nearer echo) |
| ``sonar_drift`` | sigma, cells | ``d' = max(d + b, 0)``, a ray's bias ``b += sigma * z`` a reading (0 at reset) |
| ``sonar_ar1`` | sigma, cells | ``d' = max(d + e, 0)``, ``e = 0.8 e + 0.6 sigma z`` a reading (AR(1), 0 at reset) |
| ``bearing_flip`` | p | with probability p the bearing reads one sector to either side (even odds) |

``sonar_drift`` and ``sonar_ar1`` are temporally correlated: a model with state (``Kind.stateful``) gets
a dict of its own, emptied at every reset, as a fourth argument of its ``apply``. They declare no
likelihood (a reading's error depends on the episode's past), so the map filter refuses them: its Bayes
update takes each reading's error as independent of every other reading's, given the field. A stateful
model of one's own may declare a likelihood that takes the model's state as a fourth argument (what the
filter may know of the sensor's state, such as a fault flag the sensor reports): the map filter then
passes it the state of the reading it updates on. Every
model acts on the readings, before the sonar filter; one registered with ``after_filter=True`` acts on
what the filter reports instead (a fault between the filter and the agent).

A bearing sector is an octant; a sixteenth of the turn for the continuous world's fine
bearing, and 45 degrees for its continuous (sin, cos) bearing.

Every draw comes from the environment's noise generator, which is derived from the seed
given to ``reset(seed=...)`` and kept apart from the field drawing: a noisy run sees the same
fields as a clean run with the same seed, so comparisons across noise levels are paired. A
model at level 0 draws nothing, so level 0 is exactly the noiseless environment.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from physics_minefield.errors import MinefieldError

#: ``apply(distances, level, rng)`` -> noisy distances: one draw pattern a model, from the noise generator
Apply = Callable[[np.ndarray, float, np.random.Generator], np.ndarray]
#: ``likelihood(readings, distances, level)`` -> p(reading | true distance), element by element (readings and
#: distances broadcast, as an (R, 1) column of readings against (R, K) hypotheses): a density where readings
#: are spread, the probability of the reading where they are not (a dropout's ``inf``, the 0 that Gaussian
#: noise clips to, an exact reading)
Likelihood = Callable[[np.ndarray, np.ndarray, float], np.ndarray]
EXACT = 1e-9  # moves: a reading this close to a distance is that distance (a reading no noise moved)


@dataclass(frozen=True)
class Kind:
    """What a named noise model is: the levels it takes, what it acts on, its draws, and (for a sonar model)
    the likelihood of a reading given the true distance, which the map filter needs."""

    low: float
    high: float | None
    acts_on: str  # "sonar" (ray distances, in moves) or "bearing"
    apply: Apply | None = None  # sonar models: the noisy distances
    likelihood: Likelihood | None = None  # sonar models: p(reading | distance); None: the map filter refuses it
    stateful: bool = False  # apply takes a 4th argument: the model's state, a dict emptied at every reset
    after_filter: bool = False  # acts on what the sonar filter reports (a fault of the output), not on the readings


def _gauss(d: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    return np.maximum(d + sigma * rng.standard_normal(d.size), 0.0)


def _gauss_likelihood(z: np.ndarray, d: np.ndarray, sigma: float) -> np.ndarray:
    out = np.exp(-0.5 * ((z - d) / sigma) ** 2) * (1.0 / (sigma * math.sqrt(2.0 * math.pi)))
    clipped = np.broadcast_to(np.asarray(z) <= 0.0, out.shape)
    if clipped.any():  # every draw below 0 was clipped to 0: the mass below, P(N(0, 1) < -d / sigma)
        far = np.broadcast_to(d, out.shape)[clipped]
        out[clipped] = [0.5 * math.erfc(v / (sigma * math.sqrt(2.0))) for v in far]
    return out


def _mult(d: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    return d * np.exp(sigma * rng.standard_normal(d.size))


def _mult_likelihood(z: np.ndarray, d: np.ndarray, sigma: float) -> np.ndarray:
    z, d = np.broadcast_arrays(z, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.exp(-0.5 * ((np.log(z) - np.log(d)) / sigma) ** 2) / (z * sigma * math.sqrt(2.0 * math.pi))
    return np.where((z > 0.0) & np.isfinite(z) & (d > 0.0), out, 0.0)


def _dropout(d: np.ndarray, p: float, rng: np.random.Generator) -> np.ndarray:
    return np.where(rng.random(d.size) < p, np.inf, d)


def _dropout_likelihood(z: np.ndarray, d: np.ndarray, p: float) -> np.ndarray:
    exact = np.where(np.abs(d - z) <= EXACT, 1.0 - p, 0.0)
    return np.where(z == np.inf, p, exact)  # a ray that saw nothing says nothing about where the obstacle is


def _echo(d: np.ndarray, p: float, rng: np.random.Generator) -> np.ndarray:
    hit = rng.random(d.size) < p
    return np.where(hit, rng.random(d.size) * d, d)


def _echo_likelihood(z: np.ndarray, d: np.ndarray, p: float) -> np.ndarray:
    exact = np.where(np.abs(d - z) <= EXACT, 1.0 - p, 0.0)  # the true echo, as a probability
    with np.errstate(divide="ignore"):
        spurious = np.where((z >= 0.0) & (z < d), p / d, 0.0)  # u * d, u ~ U(0, 1): a density on [0, d)
    return exact + spurious


AR1 = 0.8  # sonar_ar1's correlation from one reading to the next


def _drift(d: np.ndarray, sigma: float, rng: np.random.Generator, state: dict) -> np.ndarray:
    bias = state.setdefault("bias", np.zeros(d.size))
    bias += sigma * rng.standard_normal(d.size)
    return np.maximum(d + bias, 0.0)


def _ar1(d: np.ndarray, sigma: float, rng: np.random.Generator, state: dict) -> np.ndarray:
    error = state.setdefault("error", np.zeros(d.size))
    error *= AR1
    error += sigma * math.sqrt(1.0 - AR1**2) * rng.standard_normal(d.size)
    return np.maximum(d + error, 0.0)


#: the registered models by name; ``register_noise`` adds one
MODELS: dict[str, Kind] = {
    "sonar_gauss": Kind(0.0, None, "sonar", _gauss, _gauss_likelihood),
    "sonar_mult": Kind(0.0, None, "sonar", _mult, _mult_likelihood),
    "sonar_dropout": Kind(0.0, 1.0, "sonar", _dropout, _dropout_likelihood),
    "sonar_echo": Kind(0.0, 1.0, "sonar", _echo, _echo_likelihood),
    "sonar_drift": Kind(0.0, None, "sonar", _drift, stateful=True),
    "sonar_ar1": Kind(0.0, None, "sonar", _ar1, stateful=True),
    "bearing_flip": Kind(0.0, 1.0, "bearing"),
}
BUILT_IN = frozenset(MODELS)  # the package's own models, never replaced


def register_noise(name: str, kind: Kind, replace: bool = False) -> None:
    """Add a sonar noise model under ``name`` (usable in every noise spec from then on); a bearing model is
    the package's own. A name is registered once, unless ``replace`` (a model of one's own edited in a notebook;
    the package's own models are never replaced). ``kind.apply`` must take (distances, level, rng), and a
    state dict fourth when ``kind.stateful``; ``kind.likelihood`` (readings, distances, level), and the state
    fourth when the model is stateful."""
    if not isinstance(name, str) or not name.isidentifier():
        raise MinefieldError(f"name={name!r} is not allowed: expected a name such as 'sonar_bias'")
    if name in BUILT_IN:
        raise MinefieldError(f"name={name!r} is not allowed: it is one of the package's own noise models")
    if name in MODELS and not replace:
        raise MinefieldError(
            f"name={name!r} is not allowed: a noise model of that name is registered already (replace=True replaces it)"
        )
    if not isinstance(kind, Kind) or kind.acts_on != "sonar" or kind.apply is None:
        raise MinefieldError(
            f"kind={kind!r} is not allowed: a registered model acts on the sonar (acts_on='sonar') and has an apply"
        )
    arguments = ("distances", "level", "rng", "state") if kind.stateful else ("distances", "level", "rng")
    _check_arity(name, "apply", kind.apply, arguments)
    if kind.likelihood is not None:
        _check_arity(name, "likelihood", kind.likelihood, ("readings", "distances", "level", *arguments[3:]))
    MODELS[name] = kind


def _check_arity(name: str, role: str, function: Callable, arguments: tuple[str, ...]) -> None:
    """Refuse a model's function that cannot be called with these positional arguments."""
    try:
        inspect.signature(function).bind(*arguments)
    except TypeError:
        raise MinefieldError(
            f"kind.{role} of {name!r} is not allowed: it must take {len(arguments)} arguments ({', '.join(arguments)})"
            + ("; a stateful model takes its state fourth" if "state" in arguments else "")
        ) from None
    except ValueError:  # a callable without a signature (a builtin): called as it is
        pass


@dataclass(frozen=True)
class NoiseModel:
    """One named noise model and its level."""

    name: str
    level: float

    @property
    def kind(self) -> Kind:
        """The registered model of this name."""
        return MODELS[self.name]


def parse_noise(spec: str) -> tuple[NoiseModel, ...]:
    """Parse ``"name=value,..."`` into noise models, refusing unknown names and bad levels.

    >>> parse_noise("sonar_gauss=0.5, bearing_flip=0.1")
    (NoiseModel(name='sonar_gauss', level=0.5), NoiseModel(name='bearing_flip', level=0.1))
    >>> parse_noise("")
    ()
    """
    if not isinstance(spec, str):
        raise MinefieldError(f"noise={spec!r} is not allowed: expected a string such as 'sonar_gauss=0.5' ('': none)")
    models = []
    for part in filter(None, (p.strip() for p in spec.split(","))):
        name, sep, value = part.partition("=")
        name = name.strip()
        if name not in MODELS:
            raise MinefieldError(f"noise model {name!r} is not known: expected one of {', '.join(MODELS)}")
        if not sep:
            raise MinefieldError(f"noise {part!r} has no level: write {name}=VALUE")
        try:
            level = float(value)
        except ValueError:
            raise MinefieldError(f"noise {name}={value!r} is not allowed: expected a number") from None
        low, high = MODELS[name].low, MODELS[name].high
        if not np.isfinite(level) or level < low or (high is not None and level > high):
            allowed = f"a finite level >= {low}" if high is None else f"a level in [{low}, {high}]"
            raise MinefieldError(f"noise {name}={value.strip()} is not allowed: expected {allowed}")
        if any(model.name == name for model in models):
            raise MinefieldError(f"noise {spec!r} is not allowed: model {name!r} is given twice; give each model once")
        models.append(NoiseModel(name, level))
    return tuple(models)


def noisy_distances(
    models: tuple[NoiseModel, ...],
    distances: list[float],
    rng: np.random.Generator,
    states: dict | None = None,
    after_filter: bool = False,
) -> list[float]:
    """Apply the sonar models that act before the filter (or, with ``after_filter``, those that act on its report)
    to ray distances (in moves), in the order the spec gives them; ``states`` holds each stateful model's state by
    name (the environment empties it at every reset)."""
    d = np.asarray(distances, dtype=np.float64)
    for model in models:
        if model.level != 0.0 and model.kind.acts_on == "sonar" and model.kind.after_filter == after_filter:
            if model.kind.stateful:
                d = model.kind.apply(d, model.level, rng, {} if states is None else states.setdefault(model.name, {}))
            else:
                d = model.kind.apply(d, model.level, rng)
    return d.tolist()


def bearing_shift(models: tuple[NoiseModel, ...], rng: np.random.Generator) -> int:
    """How many sectors the bearing models shift a reading: +1 or -1 per flip, 0 without one."""
    shift = 0
    for model in models:
        if model.name == "bearing_flip" and model.level > 0.0 and rng.random() < model.level:
            shift += 1 if rng.random() < 0.5 else -1
    return shift
