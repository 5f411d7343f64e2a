"""The lab's agents: the one a configuration describes (``make_agent``), the one for an environment object in
a loop written by hand (``agent_for``), and the minefield's words for their inputs and outputs, so that
learned rules read in the task's terms (``feature_names``, ``action_names``).

``agent_for`` reads the environment (through its wrappers) as the lab describes a world, resolves the
configuration the lab measured best there (the noisy preset under sonar noise on the grid, the
continuous world's values, the knowledge preset's held rules when rules are given) and builds
the agent through ``make_agent``, so a hand loop and the lab make the same decisions.
The agent it returns takes and gives the environment's own actions, and also offers
Stable-Baselines3's ``predict`` and ``learn(total_timesteps)``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from falcon_core import BPQLearner, ParameterError, TDFalcon
from physics_minefield.continuous import MinefieldContinuousEnv
from physics_minefield.env import MinefieldEnv
from physics_minefield.lab.config import ExperimentConfig, load_rules_tables
from physics_minefield.lab.env_config import ONLY, EnvConfig
from physics_minefield.lab.environments import class_path, for_agents, observation_scaler
from physics_minefield.lab.rollout import CUT, play, to_agent_action, to_env_action
from physics_minefield.lab.world_errors import reset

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


def make_env(config: ExperimentConfig) -> gym.Env:
    """The environment a configuration describes, as the agents read it."""
    return config.env.environment()


def make_agent(config: ExperimentConfig, seed: int, env: gym.Env) -> TDFalcon | BPQLearner:
    """The agent a configuration describes, sized for ``env`` (starting from its rules, when it has some)."""
    state_dim = gym.spaces.flatdim(env.observation_space)  # flattened, as the agents read it
    params = dict(config.resolved)
    if config.agent == "bp":
        return BPQLearner(state_dim, int(env.action_space.n), seed=seed, **params)
    selection = "direct" if config.agent == "da" else "enumerate"
    preset = params.pop("preset")
    params.pop("derived", None)  # the names of the values derived from the world: a record, set in params already
    if isinstance(env.action_space, gym.spaces.Discrete):
        actions = {"n_actions": int(env.action_space.n)}
    else:
        actions = {"action_dim": int(env.action_space.shape[0])}
    agent = TDFalcon(state_dim, selection=selection, seed=seed, preset=preset, **actions, **params)
    if config.rules:
        agent.insert_rules(config.parsed_rules())
    return agent


def check_agent_fits(agent: object, env: gym.Env, name: str) -> None:
    """Refuse a saved agent that cannot act in ``env``: another state width or another kind of action."""
    width = int(env.observation_space.shape[0])
    world = _world_of(getattr(agent, "context", {}))
    hint = f" (it was trained in {world})" if world else ""
    if getattr(agent, "state_dim", width) != width:
        raise ParameterError(
            f"agent={name!r} reads {agent.state_dim} state values, but this environment gives {width}{hint}: "
            "name the environment it was trained in"
        )
    steering = getattr(agent, "continuous", False)
    if isinstance(env.action_space, gym.spaces.Discrete):
        if steering:
            raise ParameterError(
                f"agent={name!r} steers with a continuous action{hint}, but this environment takes "
                f"{env.action_space.n} discrete moves: use --env continuous (its default controller steers)"
            )
        if getattr(agent, "n_actions", env.action_space.n) != env.action_space.n:
            raise ParameterError(
                f"agent={name!r} chooses among {agent.n_actions} actions{hint}, but this environment offers "
                f"{env.action_space.n}"
            )
    elif not steering:
        raise ParameterError(
            f"agent={name!r} chooses among discrete moves{hint}, but this environment steers continuously: "
            "use --env discrete, or --controller moves in the continuous world"
        )


def _world_of(context: dict) -> str:
    env = context.get("env") if isinstance(context, dict) else None
    if not isinstance(env, dict):
        return ""
    kind = env.get("kind", "discrete")
    controller = env.get("controller") or ("steering" if kind == "continuous" else None)
    return f"the {kind} world" + (f" with {controller}" if controller else "") + f", {env.get('size')} cells a side"


#: what ``learn`` takes as Stable-Baselines3 calls it (a training budget), against a transition
_TRAINING = {"total_timesteps", "callback", "progress_bar", "log_interval", "reset_num_timesteps", "tb_log_name"}


def env_config_of(env: gym.Env, **lab: Any) -> EnvConfig:
    """The lab's description of an environment object, read from the environment itself through its wrappers
    (``lab``: the lab's maps of its values, ``reward_range`` and ``obs_bounds``). A stock world unwrapped, or
    wrapped without a change of its spaces, is described by its options; any other by its class, with the
    object itself as what the configuration reads its spaces and observations from."""
    if not isinstance(env, gym.Env):
        raise ParameterError(
            f"env={env!r} is not allowed: expected a gymnasium.Env object, e.g. gymnasium.make('Minefield-v0')"
        )
    base = env.unwrapped
    kind = {MinefieldContinuousEnv: "continuous", MinefieldEnv: "discrete"}.get(type(base))
    same = env.observation_space == base.observation_space and env.action_space == base.action_space
    if kind is None or not same:  # a variant, any other environment, or a wrapper that changes what it shows
        return EnvConfig(kind=kind or class_path(type(base)), given=env, **lab)
    noise = ",".join(f"{model.name}={model.level!r}" for model in base.noise)
    values = {
        "kind": kind,
        "size": base.size,
        "n_mines": base.n_mines,
        "max_steps": base.max_steps,
        "reward_scheme": base.reward_scheme,
        "noise": noise,
        "sonar_filter": base.sonar_filter,
        "map_posterior": base.map_posterior or None,
    }
    values.update({name: getattr(base, name) for name in ONLY[kind]})
    return EnvConfig(**values, **lab)


def agent_for(
    env: gym.Env,
    seed: int | None = None,
    rules: str | os.PathLike | Sequence[dict] | None = None,
    total_trials: int = 3000,
    **overrides: Any,
) -> EnvAgent:
    """The TD-FALCON agent the lab runs for ``env``, sized for it, seeded with ``seed``.

    ``rules`` (a rules TOML file's path, or its ``[[rule]]`` tables as dicts) are inserted and held
    (the knowledge preset's values); ``overrides`` set single parameters (``selection="enumerate"``
    gives the lab's action enumeration). ``total_trials``, the episodes the agent will learn from in a loop of
    one's own, fits the exploration to them (epsilon reaches its floor after ``exploration_fraction`` of them;
    ``learn(total_timesteps)`` fits it to its steps instead). ``reward_range=(low, high)`` declares the range the
    world's rewards lie in (default: the one the environment declares, else [0, 1]); ``obs_bounds`` the bounds of
    its observation's entries (default: the space's, and for an unbounded entry the range seen in random
    steps of a copy of ``env``). The spaces read are those of ``env`` as given, wrappers included. What was
    applied is in ``agent.configuration`` and in the saved agent's context.
    """
    lab = {name: overrides.pop(name) for name in ("reward_range", "obs_bounds") if name in overrides}
    selection = overrides.pop("selection", "direct")
    if selection not in ("direct", "enumerate"):
        raise ParameterError(f"selection={selection!r} is not allowed: expected 'direct' or 'enumerate'")
    if isinstance(rules, (str, os.PathLike)):
        rules = load_rules_tables(rules, "rules=")
    config = ExperimentConfig(
        agent="da" if selection == "direct" else "ae",
        trials=total_trials,
        env=env_config_of(env, **lab),
        params=overrides,
        rules=tuple(rules or ()),
    )
    agent = make_agent(config, seed, env)
    agent.context["env"] = config.env.to_dict()
    agent.context["agent_for"] = {"resolved_params": dict(config.resolved), "rules": len(config.rules)}
    return EnvAgent(agent, env, config)


class EnvAgent:
    """A TD-FALCON agent bound to one environment: ``act`` gives the action the environment takes as it is and
    ``learn`` takes that action back (a continuous action mapped onto the Box bounds, by the lab's one mapping);
    ``predict`` and ``learn(total_timesteps)`` are Stable-Baselines3's, for the tools built on them. Every other
    attribute (``rules``, ``save``, ``n_nodes``, ``exploration``, ...) is the agent's own."""

    def __init__(self, agent: TDFalcon, env: gym.Env, configuration: ExperimentConfig) -> None:
        self.agent = agent
        self.env = env
        # flattened and scaled into [0, 1] from the bounds (None: it is such a vector)
        self._scale = observation_scaler(env.observation_space, configuration.env.obs_bounds)
        self._memories: dict[int, object] = {}  # predict's episode memories, one a row of a batch
        self.configuration = configuration  # the lab's configuration this agent was built from
        self._given: tuple[object, object] | None = None  # the last action act gave, and the agent's own of it

    def __getattr__(self, name: str) -> Any:
        return getattr(self.agent, name)

    def act(self, state: object, mask: object = None, explore: bool = True) -> int | np.ndarray:
        """The agent's action for ``state`` in the environment's own terms (see ``TDFalcon.act``)."""
        chosen = self.agent.act(self._observed(state), mask, explore)
        given = to_env_action(self.env, chosen)
        self._given = (given, chosen)  # learn takes the action back as the agent chose it, not rounded twice
        return given

    def _observed(self, observation: object) -> object:
        """An observation of the environment as the agent reads it: scaled into [0, 1] by the space's bounds."""
        return observation if self._scale is None else self._scale(observation)

    def _agent_action(self, action: object) -> object:
        """An environment's action in the agent's terms: the agent's own when it is the one ``act`` gave."""
        given = self._given
        if given is not None and np.array_equal(np.asarray(action), np.asarray(given[0])):
            return given[1]
        return to_agent_action(self.env, action)

    def learn(self, *args: Any, **kwargs: Any) -> Any:
        """Either one transition, as ``TDFalcon.learn`` takes it but with the environment's action (returns the new
        Q), or Stable-Baselines3's ``learn(total_timesteps, callback=None, progress_bar=False)``: train on the
        environment the agent was made for for that many steps (returns the agent)."""
        if (len(args) == 1 or "total_timesteps" in kwargs) and len(args) <= 1 and set(kwargs) <= _TRAINING:
            return self._train(*args, **kwargs)
        names = ("state", "action", "reward", "next_state", "terminated", "next_mask", "truncated")
        transition = {**dict(zip(names, args)), **kwargs}
        if transition.get("action") is not None:
            transition["action"] = self._agent_action(transition["action"])
        for key in ("state", "next_state"):
            if key in transition:
                transition[key] = self._observed(transition[key])
        return self.agent.learn(**transition)

    def predict(
        self,
        observation: object,
        state: object = None,
        episode_start: object = None,
        deterministic: bool = False,
    ) -> tuple[object, None]:
        """Stable-Baselines3's ``predict``: the action for one observation, or an array of them for a batch (a
        vector environment's); exploring unless ``deterministic``. ``episode_start`` (one flag, or one a row)
        starts an episode's memory afresh (``loop_break``); each row of a batch keeps a memory of its own."""
        batch = np.asarray(observation)
        starts = np.zeros(1 if batch.ndim == 1 else len(batch), bool)
        if episode_start is not None:
            starts |= np.asarray(episode_start, dtype=bool).reshape(-1)[: starts.size]
        if batch.ndim == 1:
            if starts[0]:
                self.agent.begin_episode()
            return self.act(batch, explore=not deterministic), None
        own, actions = self.agent.loops, []
        try:
            for index, row in enumerate(batch):
                if own is not None:  # the memory of this row's environment
                    if index not in self._memories:  # a memory of the agent's own kind (compiled or NumPy)
                        self._memories[index] = type(own)(own.length)
                    self.agent.loops = self._memories[index]
                    if starts[index]:
                        self.agent.loops.begin()
                actions.append(self.act(row, explore=not deterministic))
        finally:
            self.agent.loops = own
        return np.array(actions), None

    def _train(
        self,
        total_timesteps: int,
        callback: Callable[[dict, dict], bool | None] | None = None,
        progress_bar: bool = False,
        **_: Any,
    ) -> EnvAgent:
        """The lab's one episode loop (``rollout.play``) on ``self.env`` for ``total_timesteps`` steps, the
        exploration fitted to them; ``callback(locals, globals)`` after each step (False stops), as
        Stable-Baselines3 calls a plain function."""
        from tqdm import tqdm

        if isinstance(total_timesteps, bool) or not isinstance(total_timesteps, int) or total_timesteps < 1:
            raise ParameterError(f"total_timesteps={total_timesteps!r} is not allowed: expected an integer >= 1")
        agent = self.agent
        per_step = agent.params.exploration_fraction is not None  # the schedule fitted to the steps
        if per_step:
            agent.params = agent.params.planned(total_timesteps)
            agent.exploration.decay = agent.params.epsilon_decay
            agent.context["exploration"] = {"per": "step", "budget": total_timesteps}
        view = for_agents(self.env, self.configuration.env.kind, self.configuration.env.obs_bounds)
        stopped = False

        def each(action: object, decision: object, info: dict) -> bool:
            nonlocal stopped
            bar.update(1)
            if per_step:
                agent.exploration.step()
            stopped = callback is not None and callback(locals(), globals()) is False
            return stopped

        left = total_timesteps
        obs, info = reset(view, seed=agent.seed)
        with tqdm(total=total_timesteps, disable=not progress_bar, unit="step") as bar:
            while left > 0 and not stopped:
                episode = play(agent, view, obs, info, after_step=each, steps=left)
                left -= episode.decisions
                if episode.outcome != CUT:
                    if not per_step:
                        agent.exploration.step()
                    obs, info = reset(view)
        return self
