"""Tests of physics_minefield.lab.config: the experiment's configuration, its defaults and refusals."""

import contextlib
import io
import tomllib
from pathlib import Path

import pytest
import tomli_w
from helpers.commands import TINY, run_main
from helpers.fuzz import VALUES, fuzz
from hypothesis import given
from hypothesis import strategies as st

import physics_minefield  # noqa: F401  (registers the ids)
from falcon_core import TDFalcon
from physics_minefield.lab.agents import make_agent, make_env
from physics_minefield.lab.config import ExperimentConfig, resolved_params
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.sensors import SONAR_OFFSETS

DOCS = Path(__file__).resolve().parents[3] / "docs"


RECORD = tomllib.loads((DOCS / "defaults.toml").read_text())["world"]


def values(agent_params: dict) -> dict:
    """The values an agent runs with, whatever its preset is named (a world preset holds the measured arm's)."""
    return {k: v for k, v in agent_params.items() if k != "preset"}


@pytest.mark.parametrize("world", RECORD, ids=[w["name"] for w in RECORD])
def test_the_lab_default_is_the_best_held_out_arm(world):
    env = EnvConfig(**world["env"])
    best = max(world["arm"], key=lambda arm: arm["late"])
    default = values(resolved_params("da", {}, env))
    assert values(resolved_params("da", best["params"], env)) == default, best["label"]
    others = [arm for arm in world["arm"] if arm is not best]
    assert others, "a default is chosen against at least one other measured arm"
    assert all(values(resolved_params("da", arm["params"], env)) != default for arm in others)


@pytest.mark.parametrize("world", RECORD, ids=[w["name"] for w in RECORD])
def test_every_recorded_figure_is_quoted_on_the_results_page(world):
    results = "\n".join(page.read_text() for page in sorted((DOCS / "results").glob("*.md")))
    missing = [arm["quote"] for arm in world["arm"] if arm["quote"] not in results]
    assert missing == []


def test_the_grid_world_runs_the_library_default_with_loops_broken_at_decision_time():
    lab = resolved_params("da", {}, EnvConfig())
    assert lab == {"preset": "grid", **TDFalcon(13, n_actions=5, loop_break=3).params.to_dict()}
    assert TDFalcon(13, n_actions=5, preset="grid").params == TDFalcon(13, n_actions=5, loop_break=3).params
    assert TDFalcon(13, n_actions=5).params.loop_break is None  # the library's own default keeps no memory


def test_steering_adds_a_lattice_of_the_ray_directions_and_the_two_sided_bound():
    lab = resolved_params("da", {}, EnvConfig(kind="continuous"))
    library = TDFalcon(6, action_dim=1).params.to_dict()
    assert lab["preset"] == "steering" and lab["explore_lattice"] == len(SONAR_OFFSETS) == 5
    assert lab["bound"] == "both" and library["bound"] == "upper"
    changed = ("preset", "explore_lattice", "bound")
    assert {k: v for k, v in lab.items() if k not in changed} == {k: v for k, v in library.items() if k not in changed}


def test_the_five_moves_of_the_continuous_world_verify_through_containing_boxes():
    lab = resolved_params("da", {}, EnvConfig(kind="continuous", controller="moves"))
    library = TDFalcon(13, n_actions=5).params.to_dict()
    added = {"containment": 0.99, "verify_margin": 0.4, "lookup_containment": True}
    assert lab == {"preset": "moves", **library, **added}
    assert all(library[k] != v for k, v in added.items())
    config = ExperimentConfig(env=EnvConfig(kind="continuous", controller="moves"))
    agent = make_agent(config, 0, make_env(config))
    assert {k: getattr(agent.params, k) for k in added} == added


@pytest.mark.parametrize("kind, controller", [("continuous", "moves"), ("continuous", None)])
def test_a_named_preset_or_another_agent_gets_nothing_added(kind, controller):
    env = EnvConfig(kind=kind, controller=controller)
    preset = "robust" if controller == "moves" else "continuous"
    assert resolved_params("da", {"preset": preset}, env) == {
        "preset": preset,
        **TDFalcon(6, **({"n_actions": 5} if controller else {"action_dim": 1}), preset=preset).params.to_dict(),
    }
    if controller == "moves":
        assert resolved_params("ae", {}, env)["verify_margin"] is None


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


@pytest.mark.parametrize("agent", ["bp", "ae"])
def test_an_agent_that_cannot_drive_the_continuous_world_is_refused_before_anything_is_written(tmp_path, agent, capsys):
    out = tmp_path / "run"
    assert run_main(["train", "--env", "continuous", "--agent", agent, "--out", str(out), *TINY]) == 2
    assert "not allowed" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("toml", "message"),
    [("trials = 5\nenv = 3\n", "env=3"), ("trials = 5\nparams = 3\n", "params=3")],
    ids=["env", "params"],
)
def test_a_toml_with_a_number_for_a_table_gives_one_line(tmp_path, capsys, toml, message):
    config = tmp_path / "c.toml"
    config.write_text(toml)
    assert run_main(["train", "--config", str(config), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


RULES = Path(__file__).resolve().parents[3] / "examples" / "minefield_rules.toml"


def test_a_rules_file_with_a_bad_rule_is_refused_before_anything_is_written(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(RULES.read_text() + '\n[[rule]]\nif = { "sonar[nowhere]" = [0.0, 1.0] }\nthen = "forward"\n')
    out = tmp_path / "run"
    assert run_main(["train", "--rules", str(bad), "--trials", "5", "--out", str(out), "--quiet"]) == 2
    assert "rule 10: unknown feature 'sonar[nowhere]'" in capsys.readouterr().err
    assert not out.exists()


FAST = ["--trials", "3", "--evaluation-episodes", "0", *TINY]


def one_line_refusal(capsys, words: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


@pytest.mark.parametrize(
    "text, words",
    [
        (b"rules = 5\n", "rules=5 is not allowed"),
        (b"trials = 5\n# \xff\xfe\n", "not UTF-8"),
        (b"noise = 0.5\n", "unknown configuration key 'noise'"),
        (b"[env]\nnoise = 0.5\n", "noise=0.5 is not allowed"),
        (b'[env]\nkind = "continuous"\nspeed_control = 1\n', "speed_control=1 is not allowed"),
        (b"[params]\nlearning_rate = true\n", "learning_rate=True is not allowed"),
        (b"[params]\ncomplement_state = [1.9]\n", "complement_state=[1.9] is not allowed"),
    ],
    ids=["rules-int", "not-utf8", "top-level-noise", "noise-number", "speed-int", "rate-bool", "index-float"],
)
def test_a_toml_value_of_the_wrong_type_is_refused_in_one_line(tmp_path, capsys, text, words):
    path = tmp_path / "c.toml"
    path.write_bytes(text)
    assert run_main(["train", "--config", str(path), "--out", str(tmp_path / "out"), *FAST]) == 2
    one_line_refusal(capsys, words)
    assert not (tmp_path / "out").exists()


CORRIDOR = f"{Path(__file__).resolve().parents[3] / 'examples' / 'variants' / 'corridor.py'}:Corridor"


def test_a_world_no_preset_knows_runs_the_values_its_declaration_derives_and_records_them():
    """The corridor (2 entries, 3 actions): a small state, so no containment and exploration over the whole run;
    a user's value wins over a derived one; a world the lab knows derives nothing; AE derives nothing."""
    resolved = ExperimentConfig(agent="da", env=EnvConfig(kind=CORRIDOR)).resolved
    assert resolved["preset"] == "robust" and resolved["derived"] == ["containment", "exploration_fraction"]
    assert resolved["containment"] is None and resolved["exploration_fraction"] == 1.0
    mine = ExperimentConfig(agent="da", env=EnvConfig(kind=CORRIDOR), params={"containment": 0.9}).resolved
    assert mine["containment"] == 0.9 and mine["exploration_fraction"] == 1.0
    assert "derived" not in ExperimentConfig(agent="da", env=EnvConfig(kind="discrete")).resolved
    assert "derived" not in ExperimentConfig(agent="ae", env=EnvConfig(kind=CORRIDOR)).resolved
    named = ExperimentConfig(agent="da", env=EnvConfig(kind=CORRIDOR), params={"preset": "paper"}).resolved
    assert "derived" not in named and named["containment"] is None and named["exploration_fraction"] is None


def test_the_two_control_vehicles_run_the_vehicle_preset():
    for controller in ("bicycle", "differential"):
        resolved = ExperimentConfig(agent="da", env=EnvConfig(kind="continuous", controller=controller)).resolved
        assert resolved["preset"] == "vehicle" and resolved["explore_lattice"] == 3 and "derived" not in resolved
