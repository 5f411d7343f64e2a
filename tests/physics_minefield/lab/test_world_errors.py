"""Tests of physics_minefield.lab.world_errors: a broken user world refused in one line."""

import contextlib
import io
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers.commands import run_main
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import physics_minefield  # noqa: F401  (registers the ids)
from physics_minefield.lab.cli import env_arg, main
from physics_minefield.lab.experiments import Execution
from physics_minefield.lab.world_errors import WorldError, user_code

FAST = ["--trials", "5", "--evaluation-episodes", "0", "--quiet"]


HEAD = """import gymnasium as gym
import numpy as np


class World(gym.Env):
    observation_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, n=1):
        self.n, self.calls, self.t = n, 0, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.calls += 1
        self.t += 1
        done = self.t >= 10
        return np.zeros(2, np.float32), 0.0, done, False, {"is_success": done}
"""


#: name -> (the world's code after HEAD, its class, --env-arg, the words of the line, the line the error is told at)
BROKEN = {
    "import": ("raise RuntimeError('the tide tables are missing')  # here\n", "World", [], "RuntimeError: the tide"),
    "constructor": (
        "class Broken(World):\n    def __init__(self, n=1):\n        raise ValueError('n=1 is not allowed')  # here\n",
        "Broken",
        [],
        "ValueError: n=1 is not allowed",
    ),
    "constructor-type-error": (
        "class Broken(World):\n    def __init__(self, n=1):\n        self.width = n + 1  # here\n",
        "Broken",
        ["--env-arg", "n='abc'"],
        "TypeError: can only concatenate str",
    ),
    "step-37": (
        "class Broken(World):\n    def step(self, action):\n        if self.calls == 36:\n"
        "            raise ZeroDivisionError('the 37th step divides by zero')  # here\n"
        "        return super().step(action)\n",
        "Broken",
        [],
        "ZeroDivisionError: the 37th step divides by zero",
    ),
    "reset": (
        "class Broken(World):\n    def reset(self, *, seed=None, options=None):\n"
        "        raise KeyError('charts')  # here\n",
        "Broken",
        [],
        "KeyError: 'charts'",
    ),
    "step-trips-on-an-argument": (
        "class Broken(World):\n    def step(self, action):\n        self.t += self.n  # here\n"
        "        return super().step(action)\n",
        "Broken",
        ["--env-arg", "n=abc"],
        "TypeError: unsupported operand",
    ),
    "step-returns-four": (
        "class Broken(World):\n    def step(self, action):  # here\n"
        "        obs, r, term, trunc, info = super().step(action)\n        return obs, r, term or trunc, info\n",
        "Broken",
        [],
        "step must return (observation, reward, terminated, truncated, info); it returned a tuple of 4 values",
    ),
    "reset-returns-the-observation": (
        "class Broken(World):\n    def reset(self, *, seed=None, options=None):  # here\n"
        "        return super().reset(seed=seed)[0]\n",
        "Broken",
        [],
        "reset must return (observation, info)",
    ),
    "step-info-not-a-dict": (
        "class Broken(World):\n    def step(self, action):  # here\n"
        "        obs, r, term, trunc, info = super().step(action)\n        return obs, r, term, trunc, None\n",
        "Broken",
        [],
        "with info a dict; its info is a value of type NoneType",
    ),
    "no-spaces": (
        "class Broken(gym.Env):\n    def __init__(self, n=1):  # here\n        self.n = n\n",
        "Broken",
        [],
        "the constructor must set observation_space",
    ),
}


def write_world(folder: Path, name: str) -> tuple[Path, str, list[str], str, int]:
    """The broken world ``name`` as a file in ``folder``: its path, class, --env-arg, words, and the line told."""
    code, cls, args, words = BROKEN[name]
    path = folder / f"broken_{name.replace('-', '_')}.py"
    path.write_text(HEAD + "\n\n" + code)
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if text.endswith("# here"))
    return path, cls, args, words, line


def run(argv: list[str], capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exit_info:
        code = int(exit_info.code)
    return code, capsys.readouterr().err


def assert_one_line(code: int, err: str, *words: str) -> str:
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("minefield: error: ") and "Traceback" not in err, err
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


@pytest.mark.parametrize("name", BROKEN)
def test_a_broken_world_is_one_line_naming_what_it_raised_and_where_in_the_users_file(tmp_path, capsys, name):
    path, cls, args, words, line = write_world(tmp_path, name)
    code, err = run(["train", "--env", f"{path}:{cls}", *args, *FAST, "--out", str(tmp_path / "out")], capsys)
    told = assert_one_line(code, err, words, f"({path.name}, line {line}")
    assert ("broke Gymnasium's API" in told) == (
        name in ("step-returns-four", "reset-returns-the-observation", "step-info-not-a-dict", "no-spaces")
    )


ROOT = Path(__file__).resolve().parents[3]


def test_the_packages_own_example_refusing_its_argument_is_one_line(tmp_path, capsys):
    corridor = ROOT / "examples" / "variants" / "corridor.py"
    line = next(i for i, t in enumerate(corridor.read_text().splitlines(), 1) if 'raise ValueError(f"length=' in t)
    argv = ["train", "--env", f"{corridor}:Corridor-v0", "--env-arg", "length=1", *FAST, "--out", str(tmp_path / "o")]
    code, err = run(argv, capsys)
    assert_one_line(
        code, err, "the environment raised ValueError: length=1 is not allowed", f"corridor.py, line {line}"
    )


def test_an_empty_module_name_is_one_line(tmp_path, capsys):
    code, err = run(["train", "--env", ":Good", *FAST, "--out", str(tmp_path / "o")], capsys)
    assert_one_line(code, err, "env=':Good'", "empty")


@pytest.mark.slow
def test_explain_and_video_tell_a_broken_world_in_one_line(tmp_path, capsys):
    agent = tmp_path / "good"
    assert run(["train", "--size", "6", "--mines", "2", *FAST, "--out", str(agent)], capsys)[0] == 0
    path, cls, _, words, line = write_world(tmp_path, "import")
    code, err = run(
        ["explain", str(agent / "agent-run0.npz"), "--env", f"{path}:{cls}", "--out", str(tmp_path / "x")], capsys
    )
    assert_one_line(code, err, words, f"({path.name}, line {line}")
    path, cls, _, words, line = write_world(tmp_path, "constructor")
    argv = ["video", "--env", f"{path}:{cls}", "--trials", "2", "--quiet", "--out", str(tmp_path / "v.mp4")]
    assert_one_line(*run(argv, capsys), words, f"({path.name}, line {line}")


@pytest.mark.parametrize("how", ["option", "environment"])
def test_the_whole_traceback_is_printed_with_traceback_or_minefield_traceback(tmp_path, capsys, monkeypatch, how):
    path, cls, args, words, line = write_world(tmp_path, "step-37")
    argv = ["train", "--env", f"{path}:{cls}", *FAST, "--out", str(tmp_path / "out")]
    if how == "option":
        argv = ["--traceback", *argv]
    else:
        monkeypatch.setenv("MINEFIELD_TRACEBACK", "1")
    code, err = run(argv, capsys)
    assert code == 2
    assert err.startswith("Traceback (most recent call last):") and f'File "{path}", line {line}, in step' in err
    assert "in main" in err and err.rstrip().endswith(words)  # from the command's start to the world's own line


def test_user_code_tells_what_its_body_raised_and_where_and_lets_a_stop_through():
    with pytest.raises(WorldError) as told:
        with user_code():
            {}["tide"]  # here
    line = next(i for i, text in enumerate(Path(__file__).read_text().splitlines(), 1) if 'tide"]  # here' in text)
    assert str(told.value) == f"the environment raised KeyError: 'tide' ({Path(__file__).name}, line {line}, in " + (
        "test_user_code_tells_what_its_body_raised_and_where_and_lets_a_stop_through)"
    )
    assert "Traceback (most recent call last)" in told.value.traceback_text
    with pytest.raises(KeyboardInterrupt), user_code():
        raise KeyboardInterrupt


def test_a_world_error_keeps_its_message_and_its_traceback_across_processes():
    error = WorldError("the environment raised ValueError: x (w.py, line 3, in step)", "Traceback ...\nValueError: x\n")
    copy = pickle.loads(pickle.dumps(error))
    assert copy.args == (str(error),) and copy.traceback_text == error.traceback_text and type(copy) is WorldError


@pytest.mark.slow
def test_a_world_that_raises_in_a_worker_is_one_line(tmp_path):
    path, cls, _, words, line = write_world(tmp_path, "step-37")
    command = [sys.executable, "-m", "physics_minefield.lab.cli", "train", "--env", f"{path}:{cls}", *FAST]
    command += ["--runs", "2", "--workers", "2", "--out", str(tmp_path / "out")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert_one_line(done.returncode, done.stderr, words, f"({path.name}, line {line}")


SLOW = """import gymnasium as gym
import numpy as np


class Garbage:
    def __del__(self):  # most of the time is spent here, where an exception cannot propagate
        total = 0
        for i in range(3000):
            total += i


class Slow(gym.Env):
    observation_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)
    told = False

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if not Slow.told:
            Slow.told = True
            print("ready", flush=True)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        for _ in range(20):
            Garbage()
        self.t += 1
        return np.zeros(2, np.float32), 0.0, self.t >= 20, False, {}
"""


@pytest.mark.slow
def test_sigterm_is_one_line_wherever_it_lands_and_however_often_it_comes(tmp_path):
    """A world that spends its time in ``__del__``: the stop lands where Python ignores exceptions, and used to
    print an "Exception ignored" traceback and run on."""
    (tmp_path / "slow.py").write_text(SLOW)
    signals = [(0.0, 1), (0.2, 1), (0.0, 5), (0.1, 3)]  # (seconds after the first reset, SIGTERMs 20 ms apart)
    processes = []
    for index, _ in enumerate(signals):
        command = [sys.executable, "-m", "physics_minefield.lab.cli", "train", "--env", f"{tmp_path / 'slow.py'}:Slow"]
        command += ["--trials", "100000", "--evaluation-episodes", "0", "--quiet", "--out", str(tmp_path / f"o{index}")]
        processes.append(subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    try:
        for process in processes:
            assert process.stdout.readline().strip() == "ready"
        for process, (delay, count) in zip(processes, signals):
            time.sleep(delay)
            for _ in range(count):
                process.send_signal(signal.SIGTERM)
                time.sleep(0.02)
        for process in processes:
            _, err = process.communicate(timeout=15)
            lines = err.strip().splitlines()
            # 143, or killed by a SIGTERM of the burst that came after main had given the signal back (the same
            # 143 to a shell): in both, the one line was written first
            assert process.returncode in (143, -signal.SIGTERM) and len(lines) == 1, err
            assert lines[0].startswith("minefield: stopped; the runs that had finished are kept"), err
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.communicate()


@pytest.mark.parametrize(
    "args, words",
    [
        (["--seed-groups", "0-99999999999"], "at most 10000 seed groups"),
        (["--seed-groups", "99999999999"], "at most 10000 seed groups"),
        (["--dask", ""], "dask='' is not allowed"),
        (["--env-arg", "tide=0.3", "--env-arg", "tide=0.5"], "tide=0.5 is not allowed: tide is given already"),
        (["--env-arg", "tide=nan"], "tide=nan is not allowed: expected cells/s in [0, 1]"),
    ],
    ids=["huge-range", "many-groups", "empty-dask", "repeated-env-arg", "nan-env-arg"],
)
def test_inputs_the_command_line_misread_are_refused_in_one_line(tmp_path, capsys, args, words):
    auv = ROOT / "examples" / "variants" / "auv_current.py"
    argv = ["train", "--env", f"{auv}:TidalAUV", *args, *FAST, "--out", str(tmp_path / "out")]
    code, err = run(argv, capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and words in lines[0] and "Traceback" not in err, err


def test_nan_and_infinity_are_read_as_numbers_and_an_empty_dask_address_is_refused():
    read = [env_arg(f"x={text}")[1] for text in ("nan", "inf", "-inf", "Infinity")]
    assert [str(value) for value in read] == ["nan", "inf", "-inf", "inf"] and all(type(v) is float for v in read)
    assert env_arg("x=nano") == ("x", "nano")
    with pytest.raises(ValueError, match="dask=' ' is not allowed"):
        Execution(dask=" ")


def fuzz(examples: int) -> settings:
    return settings(
        derandomize=True,
        deadline=None,
        max_examples=examples,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )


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
