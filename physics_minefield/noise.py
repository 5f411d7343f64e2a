"""Sensor noise models, applied to the physical readings before they are encoded.

A spec is a comma-separated list ``name=value`` applied in order, for example
``"sonar_gauss=0.5,bearing_flip=0.1"``. With ``d`` a ray's distance in moves (before 1/d):

| name | value | formula |
|------|-------|---------|
| ``sonar_gauss`` | sigma, cells | ``d' = max(d + sigma * z, 0)``, z ~ N(0, 1) |
| ``sonar_mult`` | sigma | ``d' = d * exp(sigma * z)``, z ~ N(0, 1) (median d) |
| ``sonar_dropout`` | p | with probability p: ``d' = inf`` (nothing in range: reads 0) |
| ``sonar_echo`` | p | with probability p: ``d' = u * d``, u ~ U(0, 1) (a spurious nearer echo) |
| ``bearing_flip`` | p | with probability p the octant moves by -1 or +1 (even odds) |

Every draw comes from the environment's ``np_random``; a model at level 0 draws nothing, so
level 0 is exactly the noiseless environment.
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
            allowed = f"[{low}, {'inf' if high is None else high}]"
            raise MinefieldError(f"noise {name}={value} is not allowed: expected a level in {allowed}")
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


def noisy_octant(models: tuple[NoiseModel, ...], octant: int, rng: np.random.Generator) -> int:
    """Apply the bearing model to a relative octant 0..7."""
    for model in models:
        if model.name == "bearing_flip" and model.level > 0.0 and rng.random() < model.level:
            octant = (octant + (1 if rng.random() < 0.5 else -1)) % 8
    return octant
