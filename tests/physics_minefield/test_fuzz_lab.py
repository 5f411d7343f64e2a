"""Random arguments for gym.make and random TOML configurations for the command line: every case either works
or is refused in the documented way (a MinefieldError from an environment; exit code 2 with one line, and nothing
left on disk, from the command line). Derandomized, so CI sees the same cases every run."""

import contextlib
import inspect
import io

import gymnasium as gym
import numpy as np
import pytest
import tomli_w
from helpers.commands import run_main
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import physics_minefield  # noqa: F401  (registers the ids)
from physics_minefield import MinefieldContinuousEnv, MinefieldEnv
from physics_minefield.errors import MinefieldError
from physics_minefield.lab.config import EnvConfig


def fuzz(examples: int) -> settings:
    return settings(
        derandomize=True,
        deadline=None,
        max_examples=examples,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )


WORDS = ["", "x", "grid", "continuous", "steering", "moves", "octant", "fine", "delayed", "immediate", "rgb_array"]
NOISE = ["sonar_gauss=0.5", "sonar_gauss=-1", "bearing_flip=0.1", "sonar_dropout=2", "gauss", "sonar_echo=0.2,x=1"]
VALUES = st.one_of(
    st.booleans(),
    st.integers(-3, 24),
    st.floats(-2, 40, allow_nan=False),
    st.sampled_from([float("nan"), float("inf")]),
    st.sampled_from(WORDS + NOISE),
    st.lists(st.integers(-1, 5), max_size=3),
)


def arguments(cls: type) -> list[str]:
    return [name for name in inspect.signature(cls.__init__).parameters if name != "self"]


@pytest.mark.slow
@fuzz(200)
@given(
    st.sampled_from(["Minefield-v0", "MinefieldContinuous-v0"]),
    st.data(),
)
def test_random_environment_arguments_are_refused_or_make_a_working_environment(env_id, data):
    names = arguments(MinefieldEnv if env_id == "Minefield-v0" else MinefieldContinuousEnv)
    kwargs = data.draw(st.dictionaries(st.sampled_from(names), VALUES, max_size=4))
    if "render_mode" in kwargs:  # gym.make itself reads it as a string before the environment is made
        kwargs["render_mode"] = data.draw(st.sampled_from([None, "rgb_array", "human", "x"]))
    if isinstance(kwargs.get("size"), int) and kwargs["size"] > 12:
        kwargs["size"] = 12  # a large field only costs time
    try:
        env = gym.make(env_id, **kwargs)
        obs, info = env.reset(seed=0)
    except MinefieldError:
        return
    assert env.observation_space.contains(obs)
    for _ in range(5):
        action = env.action_space.sample(mask=info["action_mask"] if env_id == "Minefield-v0" else None)
        obs, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(obs) and np.isfinite(reward)
        if terminated or truncated:
            obs, info = env.reset()


def step_validly(env, env_id: str, info: dict, after: str) -> dict:
    """Take an action the environment must accept (the first allowed move, or no steering) and check what it
    returns; reset when the episode ends. Returns the info to take the next one from."""
    action = int(np.flatnonzero(info["action_mask"])[0]) if env_id == "Minefield-v0" else np.zeros(1, np.float32)
    obs, reward, terminated, truncated, info = env.step(action)
    assert env.observation_space.contains(obs) and np.isfinite(reward), f"a valid step after {after} gave {obs!r}"
    return env.reset(seed=0)[1] if terminated or truncated else info


def result_or_refusal(name: str, value, call, **kwargs):
    """What ``call(value)`` (or ``call(**kwargs)``) returns, or None when it is refused with a MinefieldError that
    names ``name=value``."""
    try:
        return call(**kwargs) if kwargs else call(value)
    except MinefieldError as error:
        assert f"{name}={value!r}" in str(error), f"the refusal of {name}={value!r} does not name it: {error}"
        return None


#: the fuzzed values, and None and {} (the reset options that work)
ACTIONS_OR_OPTIONS = st.lists(st.one_of(VALUES, st.none(), st.just({})), min_size=1, max_size=4)


@pytest.mark.slow
@fuzz(200)
@given(st.sampled_from(["Minefield-v0", "MinefieldContinuous-v0"]), ACTIONS_OR_OPTIONS)
def test_random_actions_and_reset_options_are_refused_or_work(env_id, actions):
    """Each random action and each random reset option is either refused with a MinefieldError naming it, or
    works (a step returns an observation of the space and a finite reward; a reset an observation of the space);
    either way the environment then takes a valid step, without a reset after a refusal."""
    env = gym.make(env_id)
    for value in actions:
        _, info = env.reset(seed=0)
        stepped = result_or_refusal("action", value, env.step)
        if stepped is not None:
            obs, reward, terminated, truncated, info = stepped
            assert env.observation_space.contains(obs), f"action={value!r} gave {obs!r}"
            assert np.isfinite(reward), f"action={value!r} gave the reward {reward!r}"
            if terminated or truncated:
                _, info = env.reset(seed=0)
        info = step_validly(env, env_id, info, f"action={value!r}")
        reset = result_or_refusal("options", value, env.reset, seed=0, options=value)
        if reset is not None:
            obs, info = reset
            assert env.observation_space.contains(obs), f"options={value!r} gave {obs!r}"
        step_validly(env, env_id, info, f"options={value!r}")


ENV_KEYS = [name for name in EnvConfig.__dataclass_fields__]
TOP_KEYS = ["agent", "trials", "runs", "seed", "block", "evaluation_episodes", "rules", "rules_from", "bogus"]
PARAM_KEYS = ["preset", "rho", "learning_rate", "complement_state", "containment", "q_window", "bound", "hidden"]
TOML_VALUES = st.one_of(VALUES, st.sampled_from(["da", "ae", "bp", "robust", "paper", "noisy"]))
CONFIGS = st.fixed_dictionaries(
    {},
    optional={
        "top": st.dictionaries(st.sampled_from(TOP_KEYS), TOML_VALUES, max_size=3),
        "env": st.one_of(st.dictionaries(st.sampled_from(ENV_KEYS), TOML_VALUES, max_size=3), TOML_VALUES),
        "params": st.one_of(st.dictionaries(st.sampled_from(PARAM_KEYS), TOML_VALUES, max_size=3), TOML_VALUES),
    },
)


@pytest.mark.slow
@fuzz(60)
@given(CONFIGS, st.integers(0, 10**6))
def test_a_random_toml_configuration_runs_or_is_refused_in_one_line_leaving_nothing(tmp_path_factory, config, key):
    folder = tmp_path_factory.mktemp("toml")
    table = dict(config.get("top", {}))
    for name in ("env", "params"):
        if name in config:
            table[name] = config[name]
    if isinstance(table.get("env"), dict) and isinstance(table["env"].get("size"), int):
        table["env"]["size"] = min(table["env"]["size"], 10)  # a large field only costs time
    path = folder / "config.toml"
    path.write_text(tomli_w.dumps(table))
    out = folder / f"out-{key}"
    fast = ["--trials", "3", "--runs", "1", "--evaluation-episodes", "0", "--quiet"]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = run_main(["train", "--config", str(path), "--out", str(out), *fast])
    assert code in (0, 2), err.getvalue()
    if code == 2:
        lines = err.getvalue().strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("minefield: error: "), err.getvalue()
        assert not out.exists(), f"a refused configuration left {sorted(p.name for p in out.iterdir())}"
    else:
        assert (out / "summary.json").exists()


WORLD = """import gymnasium as gym
import numpy as np
import pytest


class World(gym.Env):
    observation_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self):
        {init}
        self.calls, self.t = 0, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        obs = np.zeros(2, np.float32)
        {reset}
        return obs, {{}}

    def step(self, action):
        self.calls += 1
        self.t += 1
        obs, done = np.zeros(2, np.float32), self.t >= 10
        {step}
        return obs, 0.0, done, False, {{}}
"""
EXCEPTIONS = ["ValueError", "TypeError", "KeyError", "RuntimeError", "ZeroDivisionError", "AttributeError", "OSError"]
#: returns that break Gymnasium's API, by the method that makes them
BAD_RETURNS = {
    "reset": ["return obs", "return (obs,)", "return obs, None", "return obs, {}, {}"],
    "step": [
        "return obs, 0.0, done, {}",
        "return None",
        "return obs, 0.0, done, False, []",
        "return obs, 'x', done, False, {}",
    ],
}
BREAKS = st.one_of(
    st.tuples(
        st.just("raise"),
        st.sampled_from(["module", "init", "reset", "step"]),
        st.sampled_from(EXCEPTIONS),
        st.text(st.sampled_from("ab \n'\"{}:=\t"), max_size=12),
        st.integers(1, 45),
    ),
    st.sampled_from([("return", method, text, "", 1) for method, texts in BAD_RETURNS.items() for text in texts]),
)


@pytest.mark.slow
@fuzz(25)
@given(BREAKS)
def test_a_random_broken_world_is_refused_in_one_line_that_names_it(tmp_path_factory, broken):
    """A world that raises a random exception with a random message (newlines too) at import, in its constructor,
    at a random reset or step, or that returns what Gymnasium's API does not allow: exit 2 and one line, naming the
    exception or the API and the user's file."""
    how, method, kind, message, at = broken
    statement = f"raise {kind}({message!r})" if how == "raise" else kind
    if how == "raise" and method == "step":  # at a random step of the 50 the run takes
        statement = f"if self.calls == {at}:\n            {statement}"
    lines = {name: "pass" for name in ("init", "reset", "step")}
    if method != "module":
        lines[method] = statement
    source = WORLD.format(**lines) + (f"\n{statement}\n" if method == "module" else "")
    folder = tmp_path_factory.mktemp("world")
    (folder / "fuzzed_world.py").write_text(source)
    err = io.StringIO()
    argv = ["train", "--env", f"{folder / 'fuzzed_world.py'}:World", "--trials", "5", "--evaluation-episodes", "0"]
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = run_main([*argv, "--quiet", "--out", str(folder / "out")])
    lines = err.getvalue().strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("minefield: error: the environment"), err.getvalue()
    assert "fuzzed_world.py, line " in lines[0], lines[0]
    assert (kind in lines[0]) if how == "raise" else ("broke Gymnasium's API" in lines[0]), lines[0]
