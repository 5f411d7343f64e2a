"""The README's hand-written loop, with the agent's keyword arguments and the seeds from the command line.

    python examples/hand_loop.py "dict(selection='enumerate')" 101,102 1500

prints, per seed, the success rate after trial 1000 (of the given number of trials) and the nodes:
what a user who builds an agent by hand gets, outside the lab.
"""

import ast
import sys

import gymnasium as gym
import numpy as np

import physics_minefield  # noqa: F401 - registers Minefield-v0
from falcon_core import TDFalcon


def train(agent: object, env: gym.Env, seed: int, trials: int) -> list[bool]:
    """The README's loop: ``agent`` learns on ``env`` for ``trials`` trials from ``seed``; each trial's success."""
    obs, info = env.reset(seed=seed)
    successes = []
    for _ in range(trials):
        done = False
        while not done:
            action = agent.act(obs, info["action_mask"])
            next_obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            agent.learn(obs, action, reward, next_obs, terminated, info["action_mask"], truncated=truncated)
            obs = next_obs
        successes.append(info["outcome"] == "success")
        agent.exploration.step()
        obs, info = env.reset()
    return successes


def main(arguments: list[str]) -> None:
    call = ast.parse(arguments[0], mode="eval").body
    kwargs = {k.arg: ast.literal_eval(k.value) for k in call.keywords}  # dict(name=value, ...)
    seeds = [int(s) for s in arguments[1].split(",")]
    trials = int(arguments[2])
    for seed in seeds:
        agent = TDFalcon(state_dim=13, n_actions=5, seed=seed, **kwargs)
        successes = train(agent, gym.make("Minefield-v0"), seed, trials)
        print(f"{kwargs} seed {seed}: success after trial 1000 {np.mean(successes[1000:]):.3f}, {agent.n_nodes} nodes")


if __name__ == "__main__":
    usage = f"usage: python {sys.argv[0]} AGENT_KWARGS SEEDS TRIALS, for example\n{__doc__.splitlines()[2]}"
    if len(sys.argv) != 4:
        sys.exit(usage)
    try:
        main(sys.argv[1:])
    except (SyntaxError, ValueError, AttributeError) as error:  # a malformed argument: say which, then how
        sys.exit(f"{type(error).__name__}: {error}\n{usage}")
