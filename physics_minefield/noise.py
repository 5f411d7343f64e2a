"""Sensor noise models, applied to the physical readings before they are encoded.

A spec is a comma-separated list ``name=value`` applied in order, for example
``"sonar_gauss=0.5,bearing_flip=0.1"``. With ``d`` a ray's distance in moves (before 1/d):

| name | value | formula |
|------|-------|---------|
| ``sonar_gauss`` | sigma, cells | ``d' = max(d + sigma * z, 0)``, z ~ N(0, 1) |
| ``sonar_mult`` | sigma | ``d' = d * exp(sigma * z)``, z ~ N(0, 1) (median d) |
| ``sonar_dropout`` | p | with probability p: ``d' = inf`` (nothing in range: reads 0) |
| ``sonar_echo`` | p | with probability p: ``d' = u * d``, u ~ U(0, 1) (a spurious nearer echo) |
| ``bearing_flip`` | p | with probability p the bearing reads one sector to either side (even odds) |

A bearing sector is an octant; a sixteenth of the turn for the continuous world's fine
bearing, and 45 degrees for its continuous (sin, cos) bearing.

Every draw comes from the environment's noise generator, which is derived from the seed
given to ``reset(seed=...)`` and kept apart from the field drawing: a noisy run sees the same
fields as a clean run with the same seed, so comparisons across noise levels are paired. A
model at level 0 draws nothing, so level 0 is exactly the noiseless environment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physics_minefield.errors import MinefieldError

MODELS = {
    "sonar_gauss": (0.0, None),
    "sonar_mult": (0.0, None),
    "sonar_dropout": (0.0, 1.0),
    "sonar_echo": (0.0, 1.0),
    "bearing_flip": (0.0, 1.0),
}


@dataclass(frozen=True)
class NoiseModel:
    """One named noise model and its level."""

    name: str
    level: float


def parse_noise(spec: str) -> tuple[NoiseModel, ...]:
    """Parse ``"name=value,..."`` into noise models, refusing unknown names and bad levels."""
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
        low, high = MODELS[name]
        if not np.isfinite(level) or level < low or (high is not None and level > high):
            allowed = f"a finite level >= {low}" if high is None else f"a level in [{low}, {high}]"
            raise MinefieldError(f"noise {name}={value.strip()} is not allowed: expected {allowed}")
        if any(model.name == name for model in models):
            raise MinefieldError(f"noise {spec!r} is not allowed: model {name!r} is given twice; give each model once")
        models.append(NoiseModel(name, level))
    return tuple(models)


def noisy_distances(models: tuple[NoiseModel, ...], distances: list[float], rng: np.random.Generator) -> list[float]:
    """Apply the sonar models to ray distances (in moves)."""
    d = np.asarray(distances, dtype=np.float64)
    for model in models:
        if model.level == 0.0 or not model.name.startswith("sonar_"):
            continue
        if model.name == "sonar_gauss":
            d = np.maximum(d + model.level * rng.standard_normal(d.size), 0.0)
        elif model.name == "sonar_mult":
            d = d * np.exp(model.level * rng.standard_normal(d.size))
        elif model.name == "sonar_dropout":
            d = np.where(rng.random(d.size) < model.level, np.inf, d)
        elif model.name == "sonar_echo":
            hit = rng.random(d.size) < model.level
            d = np.where(hit, rng.random(d.size) * d, d)
    return d.tolist()


def bearing_shift(models: tuple[NoiseModel, ...], rng: np.random.Generator) -> int:
    """How many sectors the bearing models shift a reading: +1 or -1 per flip, 0 without one."""
    shift = 0
    for model in models:
        if model.name == "bearing_flip" and model.level > 0.0 and rng.random() < model.level:
            shift += 1 if rng.random() < 0.5 else -1
    return shift
