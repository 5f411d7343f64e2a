"""The agent for any world: in each world of the training suite, TD-FALCON with the lab's default (in a world no
preset was measured in, ``robust`` with the values the lab derives from what the world declares), with ``robust``
alone (the default before those values) and with the best other arm measured, beside PPO at equal steps and a
random policy.

    python benchmarks/any_world.py                       # fast: corridor and CartPole, 1 seed, short budgets
    python benchmarks/any_world.py --full                # the table: every world, 3 seeds, full budgets
    python benchmarks/any_world.py --full --worlds cartpole --arms default,ppo --seeds 3-5   # held out

prints a row per world and arm: late (the lab's: the success rate over the last 1000 training trials, every trial
of a run of 1000; in a Gymnasium world the mean return of the training episodes that end in the last third of its
steps), greedy (after training, on fresh episodes), nodes and microseconds per agent step; and writes
``benchmarks/any_world.json`` (rows of the same seeds and budgets are merged, so a table can be made in parts).
The minefield worlds and the corridor run through ``minefield train`` (seed s is run s % 3 of seed group s // 3:
seeds 0-2 are group 0, which chose the rules); the Gymnasium worlds through ``agent_for`` and
``learn(total_timesteps)``, and Stable-Baselines3's PPO with its defaults, on the same steps.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(__file__).with_suffix(".json")
GREEDY_EPISODES = 20  # Gymnasium worlds; the lab's worlds use --evaluation-episodes

#: each world: how it runs ("lab": minefield train with these arguments and trials; "steps": agent_for on this
#: Gymnasium id for these steps, with the world's reward and observation mapping as ``agent_for`` takes it), and
#: its best other arm measured (parameters beside the default)
WORLDS: dict[str, dict] = {
    "corridor": {
        "run": "lab",
        "args": ["--env", "examples/variants/corridor.py:Corridor-v0"],  # length 6, as docs/extending.md
        "trials": (300, 1000),
        "best": {"preset": "paper"},  # the best before the derived values (which measured higher)
    },
    "bicycle": {
        "run": "lab",
        "args": ["--env", "continuous", "--controller", "bicycle"],
        "trials": (500, 3000),
        "best": {"preset": "vehicle"},
    },
    "differential": {
        "run": "lab",
        "args": ["--env", "continuous", "--controller", "differential"],
        "trials": (500, 3000),
        "best": {"preset": "vehicle"},
    },
    "cartpole": {
        "run": "steps",
        "id": "CartPole-v1",
        "mapping": {"reward_mapping": "discounted"},  # a reward at every step (docs/explanation/method.md, section 8)
        "steps": (10_000, 50_000),
        "best": {"rho": (0.95, 0.2, 0.75), "discount": 0.99},
    },
    "acrobot": {
        "run": "steps",
        "id": "Acrobot-v1",
        "mapping": {"reward_range": (-1.0, 0.0)},  # -1 a step, 0 at the goal: after the map, 1 at the goal
        "steps": (10_000, 50_000),
        "best": {"rho": (0.95, 0.2, 0.75), "discount": 0.99, "containment": None},
    },
    "mountaincar": {
        "run": "steps",
        "id": "MountainCar-v0",
        "mapping": {"reward_range": (-1.0, 0.0)},  # -1 at every step, the goal's included
        "steps": (10_000, 50_000),
        "best": {"rho": (0.95, 0.2, 0.75), "discount": 0.99, "containment": None},
    },
}
ARMS = ("default", "robust", "best", "ppo", "random")


def arm_values(world: str, arm: str) -> dict | None:
    """The TD-FALCON parameters of ``arm`` in ``world`` beside the lab's own (None: not a TD-FALCON arm): none for
    the lab's default, the ``robust`` preset named for the default before the derived values (a named preset
    derives nothing)."""
    spec = WORLDS[world]
    if arm == "default":
        return {}
    if arm == "robust":
        return {"preset": "robust"}
    if arm == "best":
        return dict(spec["best"])
    return None


def lab_group(world: str, arm: str, group: int, full: bool, episodes: int) -> dict[int, dict]:
    """The three runs of ``minefield train`` in seed group ``group``, by seed (run r of group g is seed 3 g + r)."""
    spec = WORLDS[world]
    command = ["minefield", "train", *spec["args"], "--trials", str(spec["trials"][full]), "--runs", "3"]
    command += ["--seed-groups", f"{group}-{group}", "--evaluation-episodes", str(episodes), "--quiet"]
    command += ["--agent", "ppo"] if arm == "ppo" else ["--agent", "da"]
    for key, value in (arm_values(world, arm) or {}).items():
        if key == "preset":
            command += ["--preset", value]
        else:
            command += ["--param", f"{key}={value if isinstance(value, str) else repr(value).replace(' ', '')}"]
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        done = subprocess.run([*command, "--out", out], cwd=ROOT, capture_output=True, text=True)
        if done.returncode:
            lines = done.stderr.strip().splitlines() or ["failed"]
            raise RuntimeError(f"{' '.join(command)}: {next((x for x in lines if 'Error' in x), lines[-1])}")
        seconds = time.perf_counter() - start
        summary = json.loads((Path(out) / "summary.json").read_text())
    rows = {}
    for run in range(3):
        greedy = summary.get("greedy_per_run")
        nodes = summary.get("late_nodes_per_run")
        rows[3 * group + run] = {
            "late": summary["late_success_per_run"][run],
            "greedy": greedy[run]["success"] if greedy else None,
            "nodes": nodes[run] if nodes and arm != "ppo" else None,
            "us_step": summary["late"].get("us_agent", {}).get("mean"),
            "seconds_group": seconds,
        }
    return rows


def make_lab_env(world: str) -> gym.Env:
    """The lab world as a Gymnasium environment, for the random policy."""
    import physics_minefield  # noqa: F401  (registers the ids)

    spec = WORLDS[world]
    if world == "corridor":
        sys.path.insert(0, str(ROOT / "examples" / "variants"))
        import corridor  # noqa: F401  (registers Corridor-v0)

        return gym.make("Corridor-v0")
    return gym.make("MinefieldContinuous-v0", controller=spec["args"][-1])


def succeeded(info: dict) -> bool:
    """Whether an episode's last info says it reached its goal (the minefield's outcome, or is_success)."""
    return info.get("outcome") == "success" or bool(info.get("is_success"))


def random_lab(world: str, seed: int, trials: int) -> dict:
    """The success rate of uniformly random actions over ``trials`` episodes."""
    env = make_lab_env(world)
    env.action_space.seed(seed)
    wins = 0
    env.reset(seed=seed)
    for _ in range(trials):
        done, info = False, {}
        while not done:
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            done = terminated or truncated
        wins += succeeded(info)
        env.reset()
    return {"late": wins / trials, "greedy": wins / trials, "nodes": None, "us_step": None}


def greedy_return(env: gym.Env, act, seed: int) -> float:
    """The mean return of ``GREEDY_EPISODES`` fresh episodes under ``act(observation)``."""
    total, (obs, _) = 0.0, env.reset(seed=10_000 + seed)
    for _ in range(GREEDY_EPISODES):
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs))
            total += float(reward)
            done = terminated or truncated
        obs, _ = env.reset()
    return total / GREEDY_EPISODES


class Returns(gym.Wrapper):
    """Records each episode's return and the step it ended at."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.episodes: list[tuple[int, float]] = []
        self.steps, self.running = 0, 0.0

    def step(self, action):  # noqa: ANN001, ANN201  (Gymnasium's signature)
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps, self.running = self.steps + 1, self.running + float(reward)
        if terminated or truncated:
            self.episodes.append((self.steps, self.running))
            self.running = 0.0
        return obs, reward, terminated, truncated, info


def late_return(env: Returns, steps: int) -> float:
    """The mean return of the training episodes that ended in the last third of the steps."""
    late = [total for end, total in env.episodes if end > steps * 2 / 3]
    return statistics.mean(late) if late else float("nan")


def steps_run(world: str, arm: str, seed: int, full: bool) -> dict:
    """One seed of a Gymnasium world: train for its steps, then the greedy return on fresh episodes."""
    import physics_minefield  # noqa: F401
    from physics_minefield.lab import agent_for

    spec = WORLDS[world]
    steps = spec["steps"][full]
    env = Returns(gym.make(spec["id"]))
    if arm == "random":
        env.action_space.seed(seed)
        env.reset(seed=seed)
        while env.steps < steps:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        return {"late": late_return(env, steps), "greedy": late_return(env, steps), "nodes": None, "us_step": None}
    start = time.perf_counter()
    if arm == "ppo":
        from stable_baselines3 import PPO

        model = PPO("MlpPolicy", env, seed=seed, verbose=0, device="cpu")
        model.learn(total_timesteps=steps)
        seconds, nodes = time.perf_counter() - start, None
        greedy = greedy_return(gym.make(spec["id"]), lambda obs: model.predict(obs, deterministic=True)[0], seed)
    else:
        values = arm_values(world, arm)
        agent = agent_for(env, seed=seed, **spec["mapping"], **values)
        agent.learn(total_timesteps=steps)
        seconds, nodes = time.perf_counter() - start, agent.n_nodes

        def act(obs: np.ndarray) -> object:
            return agent.predict(obs, deterministic=True)[0]

        agent.agent.begin_episode()
        greedy = greedy_return(gym.make(spec["id"]), act, seed)
    return {"late": late_return(env, steps), "greedy": greedy, "nodes": nodes, "us_step": seconds / steps * 1e6}


def seed_list(text: str) -> list[int]:
    """'0-2' or '4' as the seeds it names."""
    low, _, high = text.partition("-")
    return list(range(int(low), int(high or low) + 1))


def mean(rows: list[dict], key: str) -> float | None:
    """The mean of a figure over the seeds that have it."""
    values = [r[key] for r in rows if r[key] is not None and r[key] == r[key]]
    return statistics.mean(values) if values else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--worlds", default=None, help=f"comma-separated, of {', '.join(WORLDS)} (fast: corridor,cartpole)"
    )
    parser.add_argument("--arms", default=",".join(ARMS), help=f"comma-separated, of {', '.join(ARMS)}")
    parser.add_argument("--seeds", type=seed_list, default=None, help="e.g. 0-2 (fast: 0; full: 0-2)")
    parser.add_argument("--full", action="store_true", help="the table's budgets: 1000/3000 trials, 50,000 steps")
    parser.add_argument("--evaluation-episodes", type=int, default=200, help="greedy episodes of the lab's worlds")
    args = parser.parse_args()
    worlds = args.worlds.split(",") if args.worlds else (list(WORLDS) if args.full else ["corridor", "cartpole"])
    arms = args.arms.split(",")
    seeds = args.seeds or ([0, 1, 2] if args.full else [0])
    for name, allowed in (("--worlds", WORLDS), ("--arms", ARMS)):
        bad = [w for w in (worlds if name == "--worlds" else arms) if w not in allowed]
        if bad:
            parser.error(f"{name}={bad[0]!r} is not allowed: expected one of {', '.join(allowed)}")
    for world in worlds:
        for arm in arms:
            groups: dict[int, dict[int, dict]] = {}  # a lab run covers a seed group's three seeds
            results = []
            for seed in seeds:
                if WORLDS[world]["run"] == "lab" and arm != "random":
                    if seed // 3 not in groups:
                        groups[seed // 3] = lab_group(world, arm, seed // 3, args.full, args.evaluation_episodes)
                    result = groups[seed // 3][seed]
                elif WORLDS[world]["run"] == "lab":
                    result = random_lab(world, seed, WORLDS[world]["trials"][args.full])
                else:
                    result = steps_run(world, arm, seed, args.full)
                results.append({"world": world, "arm": arm, "seed": seed, "full": args.full, **result})
            rows = json.loads(OUT.read_text())["rows"] if OUT.exists() else []  # read again: another run may write
            rows = [r for r in rows if not (r["world"] == world and r["arm"] == arm and r["full"] == args.full
                                             and r["seed"] in seeds)] + results  # fmt: skip
            print(f"{world:13s} {arm:8s} late {fmt(mean(results, 'late'))} greedy {fmt(mean(results, 'greedy'))} "
                  f"nodes {fmt(mean(results, 'nodes'), 0)} us/step {fmt(mean(results, 'us_step'), 0)}  "
                  f"late per seed {[fmt(r['late']) for r in results]}", flush=True)  # fmt: skip
            OUT.write_text(json.dumps({"rows": rows}, indent=1) + "\n")


def fmt(value: float | None, digits: int = 3) -> str:
    """A figure for the table ('-' where there is none)."""
    return "-" if value is None or value != value else f"{value:.{digits}f}"


if __name__ == "__main__":
    main()
