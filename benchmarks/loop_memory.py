"""What compiling the loop memory saves: DA act + learn with ``loop_break=3``, the Python memory against the compiled.

    python benchmarks/loop_memory.py                 # 1500 training trials, seven alternating rounds
    python benchmarks/loop_memory.py --rounds 3 --steps 2000

Trains one DA agent on the grid world (``gymnasium.make("Minefield-v0")``, ``TDFalcon(13, n_actions=5,
preset="grid", seed=0)``, the README's loop) on the compiled backend, then times ``act`` + ``learn`` through
the public API in alternating rounds with its episode memory swapped: the Python reference
(``falcon_core.loops.LoopBreaker``), the compiled one (what the compiled backend takes) and none (no
memory, the same agent's step without it). Each arm keeps playing and learning; the figure of a round
is the median step. Then the memory alone: the (state, action, mask, episode start) sequence the agent
played, replayed through each memory, per step (the replay loop's own cost, a no-op in its place, beside
it). Prints the medians and the ratio; writes ``benchmarks/loop_memory.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import physics_minefield  # noqa: F401 - registers Minefield-v0
from falcon_core import TDFalcon
from falcon_core.backends import loop_memory
from falcon_core.loops import LoopBreaker

HERE = Path(__file__).resolve().parent
LENGTH = 3  # the grid preset's loop_break
LABELS = {"python": "Python memory", "compiled": "compiled memory", "none": "no memory"}


def train(agent: TDFalcon, env: gym.Env, trials: int) -> None:
    """The README's loop for ``trials`` trials."""
    obs, info = env.reset(seed=0)
    for _ in range(trials):
        done = False
        while not done:
            action = agent.act(obs, info["action_mask"])
            nxt, reward, terminated, truncated, info = env.step(action)
            agent.learn(obs, action, reward, nxt, terminated, info["action_mask"], truncated=truncated)
            obs, done = nxt, terminated or truncated
        agent.exploration.step()
        obs, info = env.reset()


def step_costs(agent: TDFalcon, env: gym.Env, steps: int) -> float:
    """Median us of one step's ``act`` + ``learn`` (the environment's step not counted) over ``steps`` steps."""
    clock = time.perf_counter_ns
    obs, info = env.reset()
    agent.begin_episode()
    times = []
    for _ in range(steps):
        t0 = clock()
        action = agent.act(obs, info["action_mask"])
        t1 = clock()
        nxt, reward, terminated, truncated, next_info = env.step(action)
        t2 = clock()
        agent.learn(obs, action, reward, nxt, terminated, next_info["action_mask"], truncated=truncated)
        t3 = clock()
        times.append((t1 - t0) + (t3 - t2))
        obs, info = env.reset() if terminated or truncated else (nxt, next_info)
    return float(np.median(times)) / 1000.0


def replay_cost(memory: object, sequence: list[tuple], rng: np.random.Generator) -> float:
    """Mean us a step of ``memory.decide`` (and ``begin`` at an episode's start) over the recorded sequence."""
    clock = time.perf_counter_ns
    t0 = clock()
    for state, action, mask, start in sequence:
        if start:
            memory.begin()
        memory.decide(state, action, mask, rng)
    return (clock() - t0) / len(sequence) / 1000.0


class Recorder:
    """A memory that records what it is asked (state, action, mask, whether an episode started) and passes it on."""

    def __init__(self, memory: object) -> None:
        self.memory, self.calls, self.start = memory, [], True

    def begin(self) -> None:
        self.start = True
        self.memory.begin()

    def decide(self, state: object, action: int, mask: object, rng: np.random.Generator) -> int:
        self.calls.append((np.array(state), action, np.array(mask), self.start))
        self.start = False
        return self.memory.decide(state, action, mask, rng)


class NoMemory:
    """The replay loop's own cost: a memory that keeps nothing."""

    def begin(self) -> None:
        pass

    def decide(self, state: object, action: int, mask: object, rng: np.random.Generator) -> int:
        return action


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1500, help="training trials before timing (default 1500)")
    parser.add_argument("--rounds", type=int, default=7, help="alternating rounds (default 7)")
    parser.add_argument("--steps", type=int, default=3000, help="timed steps a round and arm (default 3000)")
    args = parser.parse_args()
    env = gym.make("Minefield-v0")
    agent = TDFalcon(13, n_actions=5, preset="grid", seed=0)
    assert agent.params.loop_break == LENGTH and agent.backend == "compiled", "needs the compiled kernel"
    started = time.perf_counter()
    train(agent, env, args.trials)
    training_s = time.perf_counter() - started
    memories = {"python": lambda: LoopBreaker(LENGTH), "compiled": lambda: loop_memory("compiled", LENGTH)}
    arms = {**memories, "none": lambda: None}
    times: dict[str, list[float]] = {arm: [] for arm in arms}
    for _ in range(args.rounds):
        for arm, make in arms.items():
            agent.loops = make()
            times[arm].append(step_costs(agent, env, args.steps))
    agent.loops = recorder = Recorder(loop_memory("compiled", LENGTH))  # what the memory is asked, untimed
    step_costs(agent, env, args.steps)
    replay = recorder.calls
    agent.loops = loop_memory("compiled", LENGTH)
    alone: dict[str, list[float]] = {"python": [], "compiled": [], "no-op": []}
    for _ in range(args.rounds):
        for arm in alone:
            memory = NoMemory() if arm == "no-op" else memories[arm]()
            alone[arm].append(replay_cost(memory, replay, np.random.default_rng(0)))
    medians = {arm: statistics.median(values) for arm, values in times.items()}
    alone_medians = {arm: statistics.median(values) for arm, values in alone.items()}
    ratio = medians["python"] / medians["compiled"]
    own = {arm: alone_medians[arm] - alone_medians["no-op"] for arm in memories}  # the replay loop left out
    print(f"DA act + learn, grid world, loop_break=3, {agent.n_nodes} nodes, median of {args.rounds} rounds:")
    for arm in arms:
        rounds = ", ".join(f"{t:.2f}" for t in times[arm])
        print(f"  {LABELS[arm]:16} {medians[arm]:6.2f} us a step  (rounds: {rounds})")
    shares = {arm: medians[arm] - medians["none"] for arm in memories}
    print(
        f"  python / compiled: {ratio:.2f}x; the memory's share of the step: python {shares['python']:.2f} us, "
        f"compiled {shares['compiled']:.2f} us"
    )
    print(f"the memory alone, replaying {len(replay)} recorded steps (decide, and begin at an episode start):")
    for arm, value in alone_medians.items():
        print(f"  {arm:16} {value:6.3f} us a step")
    print(
        f"  python / compiled: {alone_medians['python'] / alone_medians['compiled']:.2f}x; with the replay "
        f"loop's own {alone_medians['no-op']:.3f} us left out, {own['python'] / own['compiled']:.2f}x"
    )
    result = {
        "nodes": agent.n_nodes,
        "training_s": training_s,
        "step_us": {"rounds": times, "median": medians, "python_over_compiled": ratio},
        "memory_alone_us": {"rounds": alone, "median": alone_medians, "less_the_loop": own, "steps": len(replay)},
        **vars(args),
    }
    (HERE / "loop_memory.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
