"""Minefield-v0: API conformance, determinism, sensors, moves, collisions and episode ends."""

import pickle
import warnings
from collections import deque

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import TimeAwareObservation
from helpers.record_trajectory import PATH, STEPS, replay

import physics_minefield  # noqa: F401  (registers the ids)  # noqa: F401 - registers Minefield-v0
from physics_minefield import MinefieldContinuousEnv, MinefieldEnv, Move
from physics_minefield.errors import MinefieldError
from physics_minefield.layout import HEADING_STEPS, chebyshev
from physics_minefield.motion import destination, valid_moves


@pytest.mark.parametrize(
    "env_id, kwargs, name",
    [
        ("Minefield-v0", {"noise": 5}, "noise=5"),
        ("MinefieldContinuous-v0", {"speed_control": "no"}, "speed_control='no'"),
        ("MinefieldContinuous-v0", {"speed_control": 1}, "speed_control=1"),
        ("MinefieldContinuous-v0", {"controller": "moves", "speed_control": True}, "speed_control=True"),
    ],
    ids=["noise-int", "speed_control-str", "speed_control-int", "moves-with-speed"],
)
def test_a_wrong_environment_argument_is_refused(env_id, kwargs, name):
    with pytest.raises(MinefieldError, match=f"{name} is not allowed"):
        gym.make(env_id, **kwargs)


def test_a_string_is_no_steering_action():
    env = MinefieldContinuousEnv()
    env.reset(seed=0)
    with pytest.raises(MinefieldError, match="action='0.5' is not allowed"):
        env.step("0.5")


@pytest.mark.parametrize("options, words", [({"layot": {}}, "unknown key 'layot'"), ("x", "options='x'")])
def test_reset_refuses_options_it_would_ignore(options, words):
    env = gym.make("Minefield-v0")
    with pytest.raises(MinefieldError, match=words):
        env.reset(seed=0, options=options)
    env.reset(seed=0, options={})  # an empty dict, as vector environments pass it, is no option


@pytest.mark.parametrize(
    "env_id, kwargs, horizon",
    [("Minefield-v0", {}, 30), ("Minefield-v0", {"max_steps": 12}, 12), ("MinefieldContinuous-v0", {}, 30)],
)
def test_wrappers_that_read_the_horizon_from_the_spec_work(env_id, kwargs, horizon):
    env = TimeAwareObservation(gym.make(env_id, **kwargs))
    assert env.max_timesteps == horizon == env.unwrapped.max_steps
    obs, _ = env.reset(seed=0)
    assert obs.shape == (env.unwrapped.observation_space.shape[0] + 1,)
    assert gym.make(env.spec).unwrapped.max_steps == horizon  # the spec makes the same environment again


@pytest.mark.slow
def test_20000_steps_replay_the_recorded_observations_rewards_masks_and_outcomes():
    """Observations, rewards, masks and episode ends equal the recording over 20,000 steps."""
    recorded = np.load(PATH)
    replayed = replay(recorded["actions"])
    assert recorded["actions"].size == STEPS
    for name in ("obs", "rewards", "masks", "ends"):
        np.testing.assert_array_equal(replayed[name], recorded[name], err_msg=name)
    outcomes = recorded["ends"] // 4
    assert set(np.unique(outcomes)) >= {0, 1, 2, 3}  # the recording covers success, mine and time-out


def test_check_env_passes_without_warnings():
    env = gym.make("Minefield-v0").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)


def test_make_with_keyword_options():
    env = gym.make("Minefield-v0", size=8, n_mines=3, max_steps=12, reward_scheme="immediate", sonar_mode="continuous")
    obs, info = env.reset(seed=1)
    assert obs.shape == (13,) and env.unwrapped.size == 8 and len(env.unwrapped.layout.mines) == 3


def run_random_episodes(env, episodes, seed):
    rng = np.random.default_rng(seed)
    log = []
    obs, info = env.reset(seed=seed)
    for e in range(episodes):
        if e:
            obs, info = env.reset()
        trace = [obs.copy()]
        while True:
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            obs, reward, terminated, truncated, info = env.step(action)
            trace += [obs.copy(), reward]
            if terminated or truncated:
                log.append((trace, info["outcome"]))
                break
    return log


@pytest.mark.slow
def test_same_seed_same_hundred_episodes():
    a, b = run_random_episodes(MinefieldEnv(), 100, 7), run_random_episodes(MinefieldEnv(), 100, 7)
    for (ta, oa), (tb, ob) in zip(a, b):
        assert oa == ob and len(ta) == len(tb)
        for x, y in zip(ta, tb):
            np.testing.assert_array_equal(x, y)
    c = run_random_episodes(MinefieldEnv(), 100, 8)
    assert [o for _, o in a] != [o for _, o in c]


def test_pickle_round_trip_mid_episode_continues_identically():
    env = MinefieldEnv()
    obs, info = env.reset(seed=11)
    for _ in range(3):
        obs, _, terminated, truncated, info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
        if terminated or truncated:
            obs, info = env.reset()
    twin = pickle.loads(pickle.dumps(env))
    rng_a, rng_b = np.random.default_rng(0), np.random.default_rng(0)
    for _ in range(200):
        a = int(rng_a.choice(np.flatnonzero(info["action_mask"])))
        assert a == int(rng_b.choice(np.flatnonzero(info["action_mask"])))
        out_a, out_b = env.step(a), twin.step(a)
        np.testing.assert_array_equal(out_a[0], out_b[0])
        assert out_a[1:4] == out_b[1:4]
        info = out_a[4]
        if out_a[2] or out_a[3]:
            np.testing.assert_array_equal(env.reset()[0], twin.reset()[0])
            info = env._info()


def layout(vehicle, target, mines=(), heading=None):
    spec = {"vehicle": vehicle, "target": target, "mines": list(mines)}
    if heading is not None:
        spec["heading"] = heading
    return {"layout": spec}


def test_spec_sonar_checks_exactly():
    env = MinefieldEnv()
    obs, _ = env.reset(options=layout((3, 5), (10, 10), [(3, 2), (5, 5)], heading=0))
    np.testing.assert_allclose(obs[:5], [1 / 4, 1 / 4, 1 / 3, 1 / 6, 1 / 2], rtol=1e-6)
    obs, _ = env.reset(options=layout((0, 0), (10, 10), [], heading=0))
    np.testing.assert_allclose(obs[:5], [1, 1, 1, 1, 1 / 16], rtol=1e-6)


def test_diagonal_sonar_sees_a_diagonal_mine():
    env = MinefieldEnv()
    obs, _ = env.reset(options=layout((5, 5), (12, 12), [(7, 3)], heading=0))  # NE, two diagonal moves away
    assert obs[3] == pytest.approx(1 / 2)


def test_continuous_sonar_is_unrounded():
    env = MinefieldEnv(sonar_mode="continuous")
    obs, _ = env.reset(options=layout((3, 5), (10, 10), [(3, 2)], heading=0))
    assert obs[2] == pytest.approx(1 / 2.65, rel=1e-5)  # 3 cells minus the mine radius


@pytest.mark.parametrize(
    ("cell", "heading", "expected"),
    [
        ((0, 0), 0, [False, False, False, False, True]),  # facing N in the top-left corner: only E
        ((0, 0), 4, [True, True, True, False, False]),  # facing S: E, SE and S stay on the field
        ((15, 15), 2, [True, False, False, False, False]),  # facing E in the bottom-right corner: only N
        ((7, 0), 0, [True, False, False, False, True]),  # top edge facing N: W and E
        ((7, 7), 0, [True, True, True, True, True]),
    ],
    ids=["top-left-N", "top-left-S", "bottom-right-E", "top-edge-N", "centre"],
)
def test_masks_at_corners_and_edges(cell, heading, expected):
    np.testing.assert_array_equal(valid_moves(cell, heading, 16), expected)


def test_no_valid_move_turns_around_without_a_step():
    env = MinefieldEnv()
    _, info = env.reset(options=layout((0, 0), (8, 8), [], heading=7))  # NW into the corner
    assert env.heading == 3 and info["steps"] == 0 and info["action_mask"].any()


@pytest.mark.parametrize("octant", range(8))
@pytest.mark.parametrize("heading", [0, 2, 5])
def test_bearing_in_each_octant(octant, heading):
    env = MinefieldEnv()
    dx, dy = HEADING_STEPS[octant]
    obs, _ = env.reset(options=layout((8, 8), (8 + 3 * dx, 8 + 3 * dy), [], heading=heading))
    expected = np.zeros(8)
    expected[(octant - heading) % 8] = 1.0
    np.testing.assert_array_equal(obs[5:], expected)


def bfs_actions(env: MinefieldEnv):
    """Shortest action sequence over (cell, heading) with the five relative moves, avoiding mines."""
    lay = env.layout
    mines = set(lay.mines)
    start = (env.cell, env.heading)
    parents = {start: None}
    queue = deque([start])
    while queue:
        cell, heading = queue.popleft()
        if cell == lay.target:
            actions = []
            node = (cell, heading)
            while parents[node] is not None:
                node, action = parents[node]
                actions.append(action)
            return actions[::-1]
        for action in np.flatnonzero(valid_moves(cell, heading, lay.size)):
            nxt, h = destination(cell, heading, int(action))
            if nxt in mines:
                continue
            if not valid_moves(nxt, h, lay.size).any():
                h = (h + 4) % 8
            if (nxt, h) not in parents:
                parents[(nxt, h)] = ((cell, heading), int(action))
                queue.append((nxt, h))
    return None


@pytest.mark.slow
def test_scripted_shortest_path_agent_reaches_every_solvable_target():
    env = MinefieldEnv()
    solved = clear = 0
    for seed in range(150):
        env.reset(seed=seed)
        actions = bfs_actions(env)
        if actions is None or len(actions) > env.max_steps:
            continue
        shortest = chebyshev(env.layout.vehicle, env.layout.target)
        for action in actions:
            _, reward, terminated, truncated, info = env.step(action)
        assert info["outcome"] == "success" and terminated and reward == 1.0 and info["steps"] == len(actions)
        solved += 1
        if len(actions) == shortest:
            clear += 1
    assert solved >= 140 and clear >= 100
    empty = MinefieldEnv(n_mines=0)
    for seed in range(50):
        empty.reset(seed=seed)
        actions = bfs_actions(empty)
        assert len(actions) == chebyshev(empty.layout.vehicle, empty.layout.target)  # normalized steps 1.0


def test_mine_contact_comes_from_the_physics_even_right_after_a_reset():
    env = MinefieldEnv()
    env.reset(options=layout((5, 5), (12, 12), [(5, 4)], heading=0))
    _, reward, terminated, _, info = env.step(Move.STRAIGHT)
    assert info["outcome"] == "mine" and terminated and reward == 0.0
    env.reset(options=layout((5, 6), (12, 12), [(5, 4), (5, 5)], heading=0))  # shapes moved, not re-created
    _, _, terminated, _, info = env.step(Move.STRAIGHT)
    assert info["outcome"] == "mine" and terminated


def test_a_diagonal_move_between_two_mines_is_free():
    env = MinefieldEnv()
    env.reset(options=layout((5, 5), (12, 12), [(5, 4), (6, 5)], heading=0))
    _, _, terminated, truncated, info = env.step(Move.RIGHT_45)  # to (6, 4), between the two mines
    assert not terminated and not truncated and info["cell"] == (6, 4)


def test_time_out_is_truncation():
    env = MinefieldEnv(max_steps=3)
    env.reset(options=layout((0, 8), (15, 8), [], heading=2))
    for _ in range(3):
        _, reward, terminated, truncated, info = env.step(Move.STRAIGHT)
    assert truncated and not terminated and info["outcome"] == "timeout" and reward == 0.0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(Move.STRAIGHT)


def test_immediate_reward_scheme():
    env = MinefieldEnv(reward_scheme="immediate")
    env.reset(options=layout((0, 8), (5, 8), [], heading=2))
    _, reward, *_ = env.step(Move.STRAIGHT)
    assert reward == pytest.approx(1 / (1 + 4))


def test_invalid_action_spends_a_step_without_moving():
    env = MinefieldEnv()
    env.reset(options=layout((0, 0), (8, 8), [], heading=4))
    _, _, _, _, info = env.step(Move.RIGHT_90)  # S turned right is W: off the field
    assert info["cell"] == (0, 0) and info["steps"] == 1 and env.heading == 6


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"vehicle": (0, 0), "target": (0, 0)}, "overlaps"),
        ({"vehicle": (0, 0), "target": (1, 1), "mines": [(1, 1)]}, "overlaps"),
        ({"vehicle": (16, 0), "target": (1, 1)}, "off the field"),
        ({"vehicle": (0, 0), "target": (1, 1), "heading": 8}, "heading"),
        ({"vehicle": (0, 0), "target": (1, 1), "mine": []}, "unknown key"),
        ({"target": (1, 1)}, "vehicle"),
    ],
    ids=["target-on-vehicle", "mine-on-target", "off-field", "bad-heading", "unknown-key", "missing-vehicle"],
)
def test_bad_layouts_are_refused(spec, message):
    with pytest.raises(MinefieldError, match=message):
        MinefieldEnv().reset(options={"layout": spec})


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"size": 3}, "size"),
        ({"size": 257}, "size"),
        ({"n_mines": 255, "size": 16}, "n_mines"),
        ({"max_steps": 0}, "max_steps"),
        ({"reward_scheme": "dense"}, "reward_scheme"),
        ({"sonar_mode": "x"}, "sonar"),
        ({"render_mode": "human"}, "render_mode"),
    ],
    ids=["size-small", "size-large", "too-many-mines", "max-steps", "reward", "sonar", "render-mode"],
)
def test_bad_arguments_are_refused(kwargs, name):
    with pytest.raises(MinefieldError, match=name):
        MinefieldEnv(**kwargs)


def test_large_field_draws_and_senses():
    env = MinefieldEnv(size=256, n_mines=2000)
    obs, info = env.reset(seed=0)
    assert len(set(env.layout.mines)) == 2000 and 0 < obs[:5].min() <= 1


def test_render_returns_an_rgb_frame():
    env = MinefieldEnv(render_mode="rgb_array", frame_size=256)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8 and frame.std() > 0
    assert MinefieldEnv().render() is None
