"""Modern baselines beside the ART agents: PPO, DQN and MaskablePPO (Stable-Baselines3), and a scripted rule.

The deep-RL agents train with their libraries' own loops on ``Minefield-v0`` (the
``baselines`` extra: stable-baselines3 and sb3-contrib on a CPU build of torch). A callback
records every finished episode as a trial, in the same columns as the ART agents' trials,
and stops training after the same number of episodes. The scripted rule learns nothing: it
follows the bearing, skips masked moves and never moves toward a sonar reading of 1, a
reference for what the sensors allow; in the continuous world with the steering action it
steers along one of the five sonar rays by the same choice.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from falcon_core import Decision, EpsilonSchedule, ParameterError
from physics_minefield.continuous import BEARINGS
from physics_minefield.lab.agents import make_env, rays
from physics_minefield.lab.config import DEEP_BASELINES, ExperimentConfig
from physics_minefield.lab.environments import horizon, outcome
from physics_minefield.lab.rollout import Episode
from physics_minefield.lab.trials import play_stage, trial_record

DEEP = dict(zip(DEEP_BASELINES, ("PPO", "DQN", "MaskablePPO", "RecurrentPPO"), strict=True))  # their classes
INSTALL = (
    "the deep-RL baselines need the 'baselines' extra: install a CPU build of torch first (the CPU command of "
    "pytorch.org's install selector), then pip install '.[baselines]'"
)


def require_baselines() -> None:
    """Refuse with the install instructions when stable-baselines3 or sb3-contrib is missing."""
    try:
        import sb3_contrib  # noqa: F401
        import stable_baselines3  # noqa: F401
    except ImportError:
        raise ParameterError(INSTALL) from None


class TimedEnv(gym.Wrapper):
    """Counts the wall time spent inside the environment's step, to tell the agent's share of a training step."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.env_ns = 0

    def step(self, action: object) -> tuple:
        t0 = time.perf_counter_ns()
        out = self.env.step(action)
        self.env_ns += time.perf_counter_ns() - t0
        return out

    def action_masks(self) -> np.ndarray:
        """The wrapped environment's mask (sb3-contrib looks this method up on the outermost wrapper)."""
        return self.env.unwrapped.action_masks()


def _episode_recorder(episodes: int, run: int, timed: list[TimedEnv], parameters: int) -> object:
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeRecorder(BaseCallback):
        """One trial record per finished episode, in the order they finish; stops the library's training loop at
        the episode budget. With several environments stepped together, an episode's wall time is its share of
        the steps they took side by side (the elapsed time over the number of environments)."""

        def __init__(self) -> None:
            super().__init__()
            self.records: list[dict] = []
            now, count = time.perf_counter_ns(), len(timed)
            self._start, self._env_ns = [now] * count, [0] * count
            self._return, self._steps = [0.0] * count, [0] * count

        def _on_step(self) -> bool:
            items = zip(self.locals["dones"], self.locals["infos"], self.locals["rewards"])
            for i, (done, info, reward) in enumerate(items):
                self._return[i] += float(reward)
                self._steps[i] += 1
                if not done:
                    continue
                now = time.perf_counter_ns()
                cycle_ns = (now - self._start[i]) // len(timed)
                env_ns = timed[i].env_ns - self._env_ns[i]
                self._start[i], self._env_ns[i] = now, timed[i].env_ns
                epsilon = float(getattr(self.model, "exploration_rate", 0.0))
                cut = bool(info.get("TimeLimit.truncated", False))
                ended = outcome(info, not cut, cut)
                episode = Episode(info, ended, self._return[i], cycle_ns - env_ns, cycle_ns, self._steps[i], 0)
                self._return[i], self._steps[i] = 0.0, 0
                self.records.append(trial_record(run, len(self.records) + 1, episode, parameters, epsilon))
                if len(self.records) >= episodes:
                    return False
            return True

    return EpisodeRecorder()


class PolicyAgent:
    """A trained Stable-Baselines3 model behind the verbs the lab's evaluation and recording use."""

    def __init__(self, model: object, masked: bool, state_dim: int, recurrent: bool = False) -> None:
        self.model = model
        self.recurrent = recurrent  # an LSTM policy: its state is carried from step to step within an episode
        self._memory: object = None
        self._episode_start = True
        space = model.action_space
        self.box = None if isinstance(space, gym.spaces.Discrete) else (space.low, space.high)
        self.masked = masked
        self.state_dim = state_dim
        self.rng = np.random.default_rng(0)  # unused by the policy; kept so an evaluation can restore it
        self.exploration = EpsilonSchedule(0.0, 0.0, 0.0)
        self.backend = "stable-baselines3"
        self.last_decision = Decision(None, None, False)
        self.n_nodes = sum(int(p.numel()) for p in model.policy.parameters())  # trainable parameters
        self.context: dict = {}  # recorded beside the weights, as the lab's other agents do

    @property
    def epsilon(self) -> float:
        """Always 0: the agent never explores at random."""
        return 0.0

    def act(self, state: object, mask: object = None, explore: bool = False) -> int | np.ndarray:
        """The policy's deterministic action (the mask is passed to MaskablePPO only).

        A continuous action is returned as the lab's agents give it: scaled to [0, 1].
        """
        if self.masked:
            action, _ = self.model.predict(state, deterministic=not explore, action_masks=mask)
        elif self.recurrent:
            start = np.array([self._episode_start])
            action, self._memory = self.model.predict(
                state, state=self._memory, episode_start=start, deterministic=not explore
            )
            self._episode_start = False
        else:
            action, _ = self.model.predict(state, deterministic=not explore)
        if self.box is None:
            return int(action)
        low, high = self.box
        return np.clip((np.asarray(action, dtype=np.float64) - low) / (high - low), 0.0, 1.0)

    def begin_episode(self) -> None:
        """A new episode: a recurrent policy starts from an empty memory."""
        self._memory, self._episode_start = None, True

    def save(self, path: object) -> None:
        """Save the policy's weights as a ``.npz`` (arrays and a JSON header, no pickle)."""
        from falcon_core.io import save_archive

        arrays = {
            name.replace(".", "/"): t.detach().cpu().numpy() for name, t in self.model.policy.state_dict().items()
        }
        header = {"class": type(self.model).__name__, "state_dim": self.state_dim, "context": self.context}
        save_archive(path, header, arrays)


def train_deep(config: ExperimentConfig, run: int, env_seed: int) -> tuple[list[dict], PolicyAgent]:
    """Train PPO, DQN, MaskablePPO or RecurrentPPO (PPO with an LSTM policy; default settings) for
    ``config.trials`` episodes; the records and the policy.

    ``n_envs`` (``--param n_envs=N``, default 1) steps that many copies of the environment together
    (Stable-Baselines3's vectorised environments, seeded ``env_seed``, ``env_seed + 1``, ...): the
    episode budget is the same, the policy's forward pass is batched, and each rollout holds N
    times the library's steps.
    """
    require_baselines()
    from sb3_contrib import MaskablePPO, RecurrentPPO
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv

    algorithm = {"ppo": PPO, "dqn": DQN, "maskable-ppo": MaskablePPO, "recurrent-ppo": RecurrentPPO}[config.agent]
    policy = "MlpLstmPolicy" if config.agent == "recurrent-ppo" else "MlpPolicy"
    count = int(config.resolved.get("n_envs", 1))
    timed = [TimedEnv(make_env(config)) for _ in range(count)]
    env = timed[0] if count == 1 else DummyVecEnv([lambda e=e: e for e in timed])
    model = algorithm(policy, env, seed=env_seed, verbose=0, device="cpu")
    model.set_logger(Logger(None, []))  # no log folder: the library's default makes one in the temp folder per run
    width = int(timed[0].observation_space.shape[0])
    agent = PolicyAgent(model, config.agent == "maskable-ppo", width, recurrent=config.agent == "recurrent-ppo")
    recorder = _episode_recorder(config.trials, run, timed, agent.n_nodes)
    model.learn(total_timesteps=config.trials * horizon(timed[0]), callback=recorder)
    return recorder.records, agent


class ScriptedAgent:
    """Follow the bearing, skip masked moves, never move toward a sonar reading of 1 (nothing is learned).

    It reads the sonar of the five moves (entries 0-4) and the bearing after them, in the
    ``bearing`` encoding of the continuous world ("octant", as in the discrete world, "fine" or
    "continuous"), rounded to an octant. With ``steering`` it answers a move as the steering that
    turns the same way (-90 to +90 degrees, on the lab's [0, 1] scale), so it drives along the
    ray it checked.
    """

    #: moves (0..4 = turn -90, -45, 0, +45, +90) by preference for each relative bearing octant 0..7
    PREFERENCE = {
        b: sorted(range(5), key=lambda m, b=b: (min((m - 2 - b) % 8, (b - m + 2) % 8), abs(m - 2))) for b in range(8)
    }

    def __init__(self, state_dim: int, steering: bool = False, bearing: str = "octant", rays: int = 5) -> None:
        self.state_dim = state_dim
        self.steering = steering
        self.bearing = bearing
        self.rays = rays
        self._ray_of_move = [round(move * (rays - 1) / 4) for move in range(5)]  # the ray nearest each move
        self.rng = np.random.default_rng(0)
        self.exploration = EpsilonSchedule(0.0, 0.0, 0.0)
        self.backend = "rule"
        self.last_decision = Decision(None, None, False)
        self.n_nodes = 0
        self.context: dict = {}

    @property
    def epsilon(self) -> float:
        """Always 0: the agent never explores at random."""
        return 0.0

    def act(self, state: object, mask: object = None, explore: bool = False) -> int | np.ndarray:
        """The rule's move for ``state`` among the valid ones (``explore`` is ignored: the rule never explores)."""
        move = self._move(np.asarray(state), np.ones(5, dtype=bool) if mask is None else np.asarray(mask, dtype=bool))
        return np.array([move / 4.0]) if self.steering else move

    def _octant(self, obs: np.ndarray) -> int:
        """The target's relative bearing as an octant, 0 ahead, counted clockwise."""
        bearing = obs[self.rays : self.rays + BEARINGS[self.bearing]]
        if self.bearing == "octant":
            return int(np.argmax(bearing)) if bearing.any() else 0
        if self.bearing == "fine":
            angle = int(np.argmax(bearing)) * 2 * math.pi / BEARINGS["fine"]
        else:  # ((1 + sin) / 2, (1 + cos) / 2) of the relative angle
            angle = math.atan2(2.0 * bearing[0] - 1.0, 2.0 * bearing[1] - 1.0)
        return round(angle / (math.pi / 4)) % 8

    def _move(self, obs: np.ndarray, valid: np.ndarray) -> int:
        ranked = self.PREFERENCE[self._octant(obs)]
        for move in ranked:
            if valid[move] and obs[self._ray_of_move[move]] < 1.0:
                return move
        return next((m for m in ranked if valid[m]), ranked[0])

    def learn(self, *transition: object, **named: object) -> float:
        """Nothing is learned: returns 0 for any transition."""
        return 0.0

    def save(self, path: object) -> None:
        """Write the rule's settings and context as an agent archive that the lab's loader reads back."""
        from falcon_core.io import save_archive

        save_archive(path, {"class": "ScriptedAgent", "state_dim": self.state_dim, "context": self.context}, {})


def play_scripted(config: ExperimentConfig, run: int, env_seed: int) -> tuple[list[dict], ScriptedAgent]:
    """The scripted rule on the run's fields (the same fields the learning agents train on: ``play_stage``
    draws them from the run's seeds, which give ``env_seed``)."""
    env = make_env(config)
    width, bearing = int(env.observation_space.shape[0]), config.env.argument("bearing") or "octant"
    agent = ScriptedAgent(width, config.env.steering, bearing, rays(env))
    records, agent, _ = play_stage(config, run, agent=agent)
    return records, agent


TRAINERS: dict[str, Callable[[ExperimentConfig, int, int], tuple[list[dict], object]]] = {
    **dict.fromkeys(DEEP, train_deep),
    "scripted": play_scripted,
}
