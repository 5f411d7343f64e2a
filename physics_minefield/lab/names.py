"""The minefield's words for the agents' inputs and outputs, so that learned rules read in the task's terms."""

from __future__ import annotations

import gymnasium as gym

from falcon_core import ParameterError

SONAR = ("left", "ahead-left", "ahead", "ahead-right", "right")  # the five rays, -90 to +90 degrees
BEARINGS = ("ahead", "ahead-right", "right", "behind-right", "behind", "behind-left", "left", "ahead-left")
MOVES = ("left90", "left45", "forward", "right45", "right90")  # the five moves, as Move 0..4
#: the continuous actions of each vehicle of the continuous world
VEHICLE_ACTIONS = {"differential": ("left wheel", "right wheel"), "bicycle": ("steering", "throttle")}


def minefield(env: gym.Env) -> bool:
    """Whether ``env`` is a minefield world (a stock one or a variant built on one): its values have these names."""
    from physics_minefield.base import MinefieldBase

    return isinstance(env.unwrapped, MinefieldBase)


def rays(env: gym.Env) -> int:
    """How many sonar rays a minefield world has (five in the grid world and by default)."""
    return int(getattr(env.unwrapped, "sonar_rays", len(SONAR)))


def sonar_names(env: gym.Env) -> tuple[str, ...]:
    """The rays' names: the five by their words, more by their angles (``sonar[-67.5]``)."""
    count = rays(env)
    if count == len(SONAR):
        return tuple(f"sonar[{ray}]" for ray in SONAR)
    return tuple(f"sonar[{-90.0 + 180.0 * i / (count - 1):+g}]" for i in range(count))


def own_names(env: gym.Env, attribute: str, count: int) -> tuple[str, ...] | None:
    """The names a world gives its values itself: its ``feature_names`` or ``action_names`` (a sequence of
    strings, or a method returning one), when it has as many as ``count``; None when it gives none."""
    given = getattr(env.unwrapped, attribute, None)
    if callable(given):
        given = given()
    if given is None or isinstance(given, (str, bytes)):
        return None
    names = tuple(str(name) for name in given)
    if len(names) != count:
        raise ParameterError(
            f"{attribute} of env {type(env.unwrapped).__name__} has {len(names)} names: expected {count}, one a "
            f"{'observation entry' if attribute == 'feature_names' else 'action'}"
        )
    return names


def feature_names(env: gym.Env) -> tuple[str, ...]:
    """A name per observation value: the world's own ``feature_names`` where it gives them; else ``sonar[ray]``,
    then the bearing (``bearing=octant`` for one-hot ones) in a minefield world, ``x[i]`` in another."""
    width = gym.spaces.flatdim(env.observation_space)
    own = own_names(env, "feature_names", width)
    if own is not None:
        return own
    if not minefield(env):
        return tuple(f"x[{i}]" for i in range(width))
    sonar = sonar_names(env)
    distance = ("target distance",) if getattr(env.unwrapped, "target_distance", False) else ()
    width = int(env.observation_space.shape[0]) - len(sonar) - len(distance)
    if width == len(BEARINGS):
        return sonar + tuple(f"bearing={b}" for b in BEARINGS) + distance
    if width == 2:
        return sonar + ("bearing sin", "bearing cos") + distance
    return sonar + tuple(f"bearing=sector{i}" for i in range(width)) + distance


def action_names(env: gym.Env) -> tuple[str, ...]:
    """A name per discrete move, or per dimension of the continuous action: the world's own ``action_names``
    where it gives them, else the minefield's words (``action{i}``, ``a[i]`` elsewhere)."""
    count = int(env.action_space.n) if isinstance(env.action_space, gym.spaces.Discrete) else env.action_space.shape[0]
    own = own_names(env, "action_names", int(count))
    if own is not None:
        return own
    if isinstance(env.action_space, gym.spaces.Discrete):
        return (
            MOVES
            if minefield(env) and env.action_space.n == len(MOVES)
            else tuple(f"action{i}" for i in range(int(env.action_space.n)))
        )
    width = int(env.action_space.shape[0])
    if not minefield(env):
        return tuple(f"a[{i}]" for i in range(width))
    return VEHICLE_ACTIONS.get(getattr(env.unwrapped, "controller", "steering"), ("steering", "speed"))[:width]


def feature_ranges(env: gym.Env) -> tuple[tuple[float, float], ...]:
    """The values each observation can take: a sonar reads at least 1/(longest distance), bearings span [0, 1]."""
    if not minefield(env):
        return ((0.0, 1.0),) * gym.spaces.flatdim(env.observation_space)
    world = env.unwrapped
    longest = getattr(world, "sonar_range", None) or world.size  # continuous sonar range, or the grid's side
    width = int(env.observation_space.shape[0]) - rays(env)
    return ((1.0 / longest, 1.0),) * rays(env) + ((0.0, 1.0),) * width
