"""Speed and memory of the package, measured side by side in one process; prints a table, writes JSON.

    python benchmarks/run.py                # everything but the large task (a few minutes)
    python benchmarks/run.py --quick        # smaller samples, no 3000-trial runs (into benchmarks/quick/)
    python benchmarks/run.py --smoke        # the smallest samples that reach every figure (the tests' run)
    python benchmarks/run.py --large        # add the 64 x 64 field with 150 mines

Medians of many calls; machines here are shared and noisy, so compare ratios within one run.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np

from falcon_core import BPQLearner, TDFalcon
from physics_minefield import MinefieldContinuousEnv, MinefieldEnv
from physics_minefield.lab.config import ExperimentConfig, resolved_params
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.recording import VideoSettings, episode_frames, play_episode
from physics_minefield.lab.stats import summarize
from physics_minefield.lab.storage import atomic_write_json, versions
from physics_minefield.lab.trials import run_seeds, run_trials
from render.draw import draw_scene
from render.plots import plot_bands
from render.video import VideoWriter


def median_us(fn, repeats: int) -> float:
    """Median wall-clock microseconds of ``fn()`` over ``repeats`` calls."""
    times = []
    clock = time.perf_counter_ns
    for _ in range(repeats):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return float(np.median(times)) / 1000.0


def transitions(count: int, seed: int = 0) -> list[tuple]:
    """Real minefield transitions (random valid actions) to drive the agents with."""
    env = MinefieldEnv()
    rng = np.random.default_rng(seed)
    out = []
    obs, info = env.reset(seed=seed)
    while len(out) < count:
        action = int(rng.choice(np.flatnonzero(info["action_mask"])))
        nxt, reward, terminated, truncated, next_info = env.step(action)
        done = terminated or truncated
        out.append((obs, info["action_mask"], action, reward, nxt, done, None if done else next_info["action_mask"]))
        obs, info = env.reset() if done else (nxt, next_info)
    return out


def hold_network(agent: TDFalcon, nodes: int, states: list[np.ndarray], rng: np.random.Generator) -> None:
    """Give the agent ``nodes`` committed nodes made from real states, random actions and Q values."""
    art = agent.art
    picks = rng.integers(len(states), size=nodes)
    w1 = np.array([art.code(0, states[i]) for i in picks] + [np.ones(art.channels[0].field_dim)])
    w2 = np.vstack([np.eye(5)[rng.integers(5, size=nodes)], np.ones(5)])
    q = rng.random(nodes)
    w3 = np.vstack([np.column_stack([q, 1 - q]), [1.0, 1.0]])
    art.set_weights([w1, w2, w3])


def cycle_cost(
    kind: str, nodes: int, data: list[tuple], repeats: int, backend: str = "auto", **params: object
) -> tuple[float, int]:
    """Median microseconds of one act + learn on ``data``, with the network held near ``nodes`` (``params``: more
    TD-FALCON parameters)."""
    rng = np.random.default_rng(1)
    if kind == "bp":
        agent = BPQLearner(13, 5, seed=0, backend=backend)
    else:
        selection = "direct" if kind == "da" else "enumerate"
        agent = TDFalcon(13, n_actions=5, selection=selection, seed=0, backend=backend, **params)
        hold_network(agent, nodes, [d[0] for d in data], rng)
    index = [0]

    def one() -> None:
        obs, mask, _, reward, nxt, done, next_mask = data[index[0] % len(data)]
        index[0] += 1
        action = agent.act(obs, mask)
        agent.learn(obs, action, reward, nxt, done, next_mask)

    for _ in range(20):
        one()
    cost = median_us(one, repeats)
    return cost, agent.n_nodes


def artlib_cost(nodes: int, data: list[tuple], repeats: int) -> dict | None:
    """Action choice and TD update of artlib's TD_FALCON on the same states, or None if not installed."""
    try:
        from artlib import FuzzyART
        from artlib.reinforcement.FALCON import TD_FALCON
    except ImportError:
        return None
    state_art = FuzzyART(rho=0.25, alpha=0.1, beta=1.0)
    action_art = FuzzyART(rho=0.2, alpha=0.001, beta=1.0)
    reward_art = FuzzyART(rho=0.5, alpha=0.001, beta=1.0)
    for module, dim in ((state_art, 13), (action_art, 5), (reward_art, 1)):
        module.set_data_bounds(np.zeros(dim), np.ones(dim))
    falcon = TD_FALCON(state_art, action_art, reward_art, channel_dims=[26, 10, 2])
    rng = np.random.default_rng(0)
    states = np.array([d[0] for d in data], dtype=np.float64)
    # grow the network to about ``nodes`` clusters with high-vigilance fits of real states
    state_art.params["rho"] = 0.999
    while falcon.fusion_art.n_clusters < nodes:
        batch = states[rng.integers(len(states), size=2)]
        actions = np.eye(5)[rng.integers(5, size=2)]
        falcon.partial_fit(
            state_art.prepare_data(batch), action_art.prepare_data(actions), reward_art.prepare_data(rng.random((2, 1)))
        )
    state_art.params["rho"] = 0.25
    action_space = np.eye(5)
    index = [0]

    def choose() -> None:
        s = state_art.prepare_data(states[index[0] % len(states)][None, :])[0]
        index[0] += 1
        falcon.get_action(s, action_space=action_space)

    def update() -> None:
        i = index[0] % (len(states) - 1)
        index[0] += 1
        falcon.partial_fit(
            state_art.prepare_data(states[i : i + 2]),
            action_art.prepare_data(np.eye(5)[[data[i][2], data[i + 1][2]]]),
            reward_art.prepare_data(np.array([[data[i][3]], [data[i + 1][3]]])),
        )

    return {
        "nodes": int(falcon.fusion_art.n_clusters),
        "act_us": median_us(choose, repeats),
        "learn_us": median_us(update, repeats),
    }


def stepper(env: gym.Env, rng: np.random.Generator) -> Callable[[], None]:
    """A function that makes one step of ``env`` with pre-drawn random choices, resetting at episode ends."""
    state = {"info": env.reset(seed=0)[1], "i": 0}
    picks = rng.integers(0, 1 << 30, size=1 << 16)
    steering = rng.uniform(-1, 1, (1 << 16, 1)).astype(np.float32)

    def step() -> None:
        i = state["i"] = (state["i"] + 1) % picks.size
        if hasattr(env.action_space, "n"):
            valid = np.flatnonzero(state["info"]["action_mask"])
            action = int(valid[picks[i] % valid.size])
        else:
            action = steering[i]
        _, _, terminated, truncated, state["info"] = env.step(action)
        if terminated or truncated:
            state["info"] = env.reset()[1]

    return step


def env_costs(repeats: int, rounds: int = 40) -> dict:
    """Median microseconds of a step and a reset of each world, and of the sensor filters' steps."""
    out = {}
    for name, env in (("discrete", MinefieldEnv()), ("continuous", MinefieldContinuousEnv())):
        out[f"{name}_step_us"] = median_us(stepper(env, np.random.default_rng(0)), repeats)
        out[f"{name}_reset_us"] = median_us(env.reset, max(200, repeats // 10))
    for name, env in (
        ("noisy", MinefieldEnv(noise="sonar_gauss=0.5")),
        ("noisy_filtered", MinefieldEnv(noise="sonar_gauss=0.5", sonar_filter=3)),
    ):  # the sensor noise and the line filter, on the discrete world
        out[f"{name}_step_us"] = median_us(stepper(env, np.random.default_rng(0)), repeats)
    out.update(map_filter_costs(repeats, rounds))
    return out


def map_filter_costs(repeats: int, rounds: int = 40) -> dict:
    """The map filter's cost per step in each world: a noisy environment with and without it, stepped in
    alternating rounds so that both see the same machine, after a warm-up (the grid world's map keeps each
    pose's ray geometry); the medians of each and of their difference per round."""
    out = {}
    for world, make in (
        ("", lambda **kw: MinefieldEnv(noise="sonar_gauss=0.5", **kw)),
        ("continuous_", lambda **kw: MinefieldContinuousEnv(controller="moves", noise="sonar_gauss=0.5", **kw)),
    ):
        plain, mapped = (
            stepper(make(), np.random.default_rng(0)),
            stepper(make(sonar_filter="map"), np.random.default_rng(0)),
        )
        for _ in range(20 * repeats):
            plain()
            mapped()
        times = np.array([(median_us(plain, 200), median_us(mapped, 200)) for _ in range(rounds)])
        out[f"{world}noisy_map_step_us"] = float(np.median(times[:, 1]))
        out[f"{world}map_filter_us"] = float(np.median(times[:, 1] - times[:, 0]))
    return out


def render_costs(frames: int) -> dict:
    env = MinefieldEnv()
    agent = TDFalcon(13, n_actions=5, seed=0)
    scenes, _ = play_episode(agent, env, seed=3, trial=1)
    settings = VideoSettings(fps=30, size=512)
    scene = scenes[-1]
    draw = median_us(lambda: draw_scene(scene, 512), frames)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        count = 0
        with VideoWriter(Path(folder) / "bench.mp4", 30) as writer:
            while count < frames:
                for frame in episode_frames(scenes, settings):
                    writer.write(frame)
                    count += 1
        encode_fps = count / (time.perf_counter() - start)
    return {"draw_fps": 1e6 / draw, "draw_encode_h264_fps": encode_fps, "frame_px": 512}


TRAINED = {
    # label: (agent kind, keyword arguments of the agent)
    "DA robust": ("da", {}),
    "DA paper": ("da", {"preset": "paper"}),
    "AE shared pass": ("ae", {}),
    "AE literal": ("ae", {"enumeration": "literal"}),
    "BP": ("bp", {}),
}


def trained_run(label: str, trials: int, backend: str = "auto") -> dict:
    """Train one agent on the minefield (seed 0, run 0); its late trials give the cost at its trained size."""
    kind, kwargs = TRAINED[label]
    config = ExperimentConfig(agent=kind, trials=trials, seed=0)
    _, agent_seed = run_seeds(0, 0)
    if kind == "bp":
        agent = BPQLearner(13, 5, seed=agent_seed, backend=backend)
    else:
        # the parameters the lab resolves (the minefield's sonar complement-coded under paper and reference)
        params = resolved_params(kind, {k: v for k, v in kwargs.items() if k != "enumeration"}, config.env)
        selection = "direct" if kind == "da" else "enumerate"
        enumeration = kwargs.get("enumeration", "shared")
        agent = TDFalcon(
            13, n_actions=5, selection=selection, seed=agent_seed, backend=backend, enumeration=enumeration, **params
        )
    start = time.perf_counter()
    records, trained = run_trials(config, 0, agent=agent)
    seconds = time.perf_counter() - start
    late = records[-min(1000, trials) :]
    nodes = trained.n_nodes  # the trained size (the kernel-only measurement goes on learning)
    step_us = steady_step_cost(trained) if kind != "bp" and trained.backend == "compiled" else None
    return {
        "backend": trained.backend,
        "step_us_median": step_us,
        "seconds": seconds,
        "nodes": nodes,
        "success_late": summarize(late)["success"],
        "cycle_us_median": float(np.median([float(r["us_cycle"]) for r in late])),
        "agent_us_median": float(np.median([float(r["us_agent"]) for r in late])),
    }


def steady_step_cost(agent: TDFalcon, steps: int = 3000) -> float:
    """Median us of one step's ``act`` and ``learn`` on the trained network, through the agent's public API.

    The agent keeps learning on transitions it makes itself (late-trial exploration), so its size stays.
    """
    env = MinefieldEnv()
    obs, info = env.reset(seed=12345)
    times = []
    clock = time.perf_counter_ns
    for _ in range(steps):
        t0 = clock()
        action = agent.act(obs, info["action_mask"])
        t1 = clock()
        nxt, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        t2 = clock()
        agent.learn(obs, action, reward, nxt, done, info["action_mask"])
        t3 = clock()
        times.append((t1 - t0) + (t3 - t2))
        obs, info = env.reset() if done else (nxt, info)
    return float(np.median(times)) / 1000.0


def training_step_costs(steps: int) -> dict | None:
    """Wall microseconds per training step (environment included) of PPO and of DA, side by side; None without
    the 'baselines' extra."""
    try:
        from stable_baselines3 import PPO
    except ImportError:
        return None
    from physics_minefield.lab.baselines import TimedEnv

    env = TimedEnv(MinefieldEnv())
    # PPO's defaults (a rollout of 2048 steps) unless the sample is shorter than one rollout
    model = PPO("MlpPolicy", env, n_steps=min(2048, steps), batch_size=min(64, steps), seed=0, verbose=0, device="cpu")
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    ppo = (time.perf_counter() - start) / steps * 1e6
    ppo_env = env.env_ns / steps / 1000
    agent, env = TDFalcon(13, n_actions=5, seed=0), MinefieldEnv()
    obs, info = env.reset(seed=0)
    start, done_steps, env_ns = time.perf_counter(), 0, 0
    while done_steps < steps:
        action = agent.act(obs, info["action_mask"])
        t0 = time.perf_counter_ns()
        nxt, reward, terminated, truncated, info = env.step(action)
        env_ns += time.perf_counter_ns() - t0
        done = terminated or truncated
        agent.learn(obs, action, reward, nxt, done, info["action_mask"])
        obs = nxt
        done_steps += 1
        if done:
            agent.exploration.step()
            obs, info = env.reset()
    da = (time.perf_counter() - start) / steps * 1e6
    da_env = env_ns / steps / 1000
    return {
        "steps": steps,
        "ppo_us_per_step": ppo,
        "ppo_agent_us_per_step": ppo - ppo_env,
        "da_us_per_step": da,
        "da_agent_us_per_step": da - da_env,
        "ppo_over_da_agent": (ppo - ppo_env) / (da - da_env),
    }


def peak_memory(trials: int) -> dict:
    """Peak resident memory of a DA run in a fresh interpreter (VmHWM: ru_maxrss would carry this
    process's peak across exec)."""
    code = (
        "from physics_minefield.lab.config import ExperimentConfig\n"
        "from physics_minefield.lab.trials import run_trials\n"
        "def hwm():\n"
        "    return next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM'))\n"
        "before = hwm()\n"
        f"run_trials(ExperimentConfig(agent='da', trials={trials}), 0)\n"
        "print(before, hwm())"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    before, after = (int(v) for v in result.stdout.split())
    return {"trials": trials, "max_rss_mb": after / 1024, "growth_during_run_mb": (after - before) / 1024}


def large_task(trials: int) -> dict:
    config = ExperimentConfig(agent="da", trials=trials, seed=0, env=EnvConfig(size=64, n_mines=150, max_steps=200))
    start = time.perf_counter()
    records, agent = run_trials(config, 0)
    late = summarize(records[-min(500, trials) :])
    return {
        "trials": trials,
        "success_late": late["success"],
        "normalized_steps": late["normalized_steps"],
        "nodes": agent.n_nodes,
        "seconds": time.perf_counter() - start,
        "us_cycle": late["us_cycle"],
    }


def default_out(quick: bool) -> str:
    """Where a run writes when not told: a quick run apart from the committed figures."""
    return "benchmarks/quick/results.json" if quick else "benchmarks/results.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="smaller samples and no 3000-trial runs")
    parser.add_argument(
        "--smoke",
        action="store_true",
        help="--quick with the smallest samples that still reach every figure (the test suite's run)",
    )
    parser.add_argument("--large", action="store_true", help="also the 64 x 64 field with 150 mines")
    parser.add_argument(
        "--out",
        help="the JSON file written, growth.png beside it (default benchmarks/results.json; with --quick "
        "benchmarks/quick/results.json, so that a quick run never overwrites the committed figures)",
    )
    args = parser.parse_args()
    args.quick = args.quick or args.smoke
    args.out = args.out or default_out(args.quick)
    repeats = 30 if args.smoke else 300 if args.quick else 1000
    data = transitions(2000)
    result: dict = {"versions": versions(), "repeats": repeats, "quick": args.quick, "smoke": args.smoke}

    trials = 200 if args.smoke else 1000 if args.quick else 3000
    print(f"agents trained {trials} trials on Minefield-v0 (seed 0): act + learn, median us per step, late trials")
    print(
        f"{'agent':>16} {'backend':>9} {'nodes':>6} {'agent us':>9} {'steady us':>9} {'cycle us':>9} {'run s':>7} "
        f"{'late %':>7}"
    )
    result["trained"] = {}
    for label in TRAINED:
        backends = ("compiled", "numpy") if label in ("DA robust", "AE shared pass") and not args.quick else ("auto",)
        for backend in backends:
            r = trained_run(label, trials, backend)
            result["trained"][f"{label} ({r['backend']})"] = r
            print(
                f"{label:>16} {r['backend']:>9} {r['nodes']:>6} {r['agent_us_median']:9.1f} "
                f"{'-' if r['step_us_median'] is None else format(r['step_us_median'], '9.1f'):>9} "
                f"{r['cycle_us_median']:9.1f}"
                f" {r['seconds']:7.2f} {r['success_late'] * 100:7.1f}"
            )
    runs = result["trained"]
    da = next(r for k, r in runs.items() if k.startswith("DA robust") and r["backend"] == "compiled")
    ratios = {
        "ae_shared_over_da": next(r for k, r in runs.items() if k.startswith("AE shared"))["agent_us_median"]
        / da["agent_us_median"],
        "ae_literal_over_da": next(r for k, r in runs.items() if k.startswith("AE literal"))["agent_us_median"]
        / da["agent_us_median"],
    }
    for name in ("AE shared", "AE literal"):
        ae = next(r for k, r in runs.items() if k.startswith(name))
        key = name.lower().replace(" ", "_") + "_over_da_steady"
        ratios[key] = ae["step_us_median"] / da["step_us_median"]
    numpy_da = [r for k, r in runs.items() if k.startswith("DA robust") and r["backend"] == "numpy"]
    if numpy_da:
        ratios["da_numpy_over_compiled"] = numpy_da[0]["agent_us_median"] / da["agent_us_median"]
    result["ratios"] = ratios
    print("  " + ", ".join(f"{k} {v:.1f}x" for k, v in ratios.items()))

    print("\nagent act + learn, median us per cycle (network held at the given size, random Q values)")
    print(f"{'nodes':>6} {'DA':>9} {'DA loops':>9} {'AE':>9} {'BP':>9} {'DA numpy':>9}  (DA loops: loop_break=3)")
    result["cycles"] = []
    for nodes in (40, 200, 1000):
        da_us, _ = cycle_cost("da", nodes, data, repeats)
        loops_us, _ = cycle_cost("da", nodes, data, repeats, loop_break=3)
        ae_us, _ = cycle_cost("ae", nodes, data, repeats)
        bp_us, _ = cycle_cost("bp", nodes, data, repeats)
        da_np, _ = cycle_cost("da", nodes, data, max(100, repeats // 5), backend="numpy")
        result["cycles"].append(
            {
                "nodes": nodes,
                "da_us": da_us,
                "da_loop_break_us": loops_us,
                "ae_us": ae_us,
                "bp_us": bp_us,
                "da_numpy_us": da_np,
            }
        )
        print(f"{nodes:>6} {da_us:9.1f} {loops_us:9.1f} {ae_us:9.1f} {bp_us:9.1f} {da_np:9.1f}")

    peer = {}
    for nodes in (40, 200):
        measured = artlib_cost(nodes, data, max(50, repeats // 10))
        if measured is None:
            print("\nartlib not installed (pip install '.[bench]'): peer comparison skipped")
            break
        ae = next(c["ae_us"] for c in result["cycles"] if c["nodes"] == nodes)
        da = next(c["da_us"] for c in result["cycles"] if c["nodes"] == nodes)
        total = measured["act_us"] + measured["learn_us"]
        peer[str(nodes)] = {
            **measured,
            "artlib_cycle_us": total,
            "artlib_over_ours_da": total / da,
            "artlib_over_ours_ae": total / ae,
        }
        print(
            f"\nartlib TD_FALCON at {measured['nodes']} nodes: choice {measured['act_us']:.0f} us + update "
            f"{measured['learn_us']:.0f} us = {total:.0f} us; ours DA {da:.0f} us ({total / da:.1f}x faster), "
            f"AE {ae:.0f} us ({total / ae:.1f}x)"
        )
    result["artlib"] = peer

    print("\ncost growth with network size (DA act + learn)")
    sizes = (10, 50, 200, 1000, 5000)
    growth = [cycle_cost("da", n, data, max(100, repeats // 4))[0] for n in sizes]
    slope = float(np.polyfit(np.log(sizes), np.log(growth), 1)[0])
    tail = float(np.polyfit(np.log(sizes[2:]), np.log(growth[2:]), 1)[0])
    result["growth"] = {"nodes": list(sizes), "da_us": growth, "loglog_slope": slope, "loglog_slope_200_5000": tail}
    for n, cost in zip(sizes, growth):
        print(f"{n:>6} nodes: {cost:8.1f} us")
    print(f"log-log slope {slope:.2f} overall, {tail:.2f} from 200 to 5000 nodes (1 = linear)")
    plot_bands(
        {"DA act + learn": (list(sizes), growth, [0.0] * len(sizes))},
        Path(args.out).with_name("growth.png"),
        "committed nodes",
        "median us per cycle",
        "Cost per cycle against network size",
    )

    costs = training_step_costs(500 if args.smoke else 3000 if args.quick else 20000)
    result["training_steps"] = costs
    if costs is None:
        print("\nstable-baselines3 not installed (pip install '.[baselines]'): PPO comparison skipped")
    else:
        print(
            f"\ntraining step, PPO (defaults) against DA, {costs['steps']} steps each: "
            f"PPO {costs['ppo_us_per_step']:.0f} us "
            f"({costs['ppo_agent_us_per_step']:.0f} us agent), DA {costs['da_us_per_step']:.1f} us "
            f"({costs['da_agent_us_per_step']:.1f} us agent): {costs['ppo_over_da_agent']:.0f}x"
        )

    print("\nenvironment")
    result["env"] = env_costs(repeats, 4 if args.smoke else 40)
    for key, value in result["env"].items():
        print(f"  {key}: {value:.1f}")

    print("\nrendering at 512 x 512")
    result["render"] = render_costs(20 if args.smoke else 200 if args.quick else 600)
    fps = result["render"]
    print(f"  draw only {fps['draw_fps']:.0f} frames/s; draw + H.264 {fps['draw_encode_h264_fps']:.0f} frames/s")

    if not args.quick:
        result["memory"] = peak_memory(3000)
        print(
            f"  peak memory of a 3000-trial DA run: {result['memory']['max_rss_mb']:.0f} MB resident "
            f"(+{result['memory']['growth_during_run_mb']:.1f} MB during the run)"
        )
    if args.large:
        result["large"] = large_task(1500)
        r = result["large"]
        print(
            f"\n64 x 64 field, 150 mines, 200 steps: late success {r['success_late'] * 100:.1f}%, "
            f"{r['nodes']} nodes, {r['seconds']:.0f} s, {r['us_cycle']:.0f} us per cycle"
        )
    atomic_write_json(args.out, result)
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
