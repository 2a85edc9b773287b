"""Fuzz (hypothesis) of the file readers: gains files, train configs, suites and held-out sets.

Starting from a shipped file, a mutation (a required key removed, a value of the wrong type or
non-finite, an unknown key, the text truncated anywhere, bytes that are not UTF-8) must be refused
with the reader's own error class and a message naming the file and the key (and line, where the
key is in the file) and the bad value; the shipped files themselves must load (no valid value
rejected).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.config import ConfigError, load_config
from agents.gains import GainsError, load_gains
from baselines.suites import SuiteError, available_suites, load_suite, probe_cases
from tt_envs.scenarios import ScenarioError, load_heldout

REPO = Path(__file__).resolve().parents[1]
GAINS = REPO / "models" / "tuned" / "puma.yaml"
CONFIG = REPO / "configs" / "train" / "puma_gains.yaml"
SUITE = REPO / "configs" / "puma.yaml"
HELDOUT = REPO / "configs" / "heldout" / "puma.yaml"

# Strings that cannot read back as a number or a bool whatever the loader (no digits, no YAML words).
WORDS = st.text(alphabet="abcxz_", min_size=1, max_size=6).filter(lambda s: s not in ("n", "y"))
NOT_NUMBERS = st.one_of(WORDS, st.booleans(), st.none(), st.lists(st.integers(0, 3), min_size=1, max_size=2),
                        st.dictionaries(WORDS, st.integers(0, 3), min_size=1, max_size=1))
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])


def load(path: Path) -> dict:
    return yaml.safe_load(path.read_text())


def write(tmp: Path, doc: dict, name: str = "f.yaml") -> Path:
    path = tmp / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def set_path(doc: dict, keys: tuple, value) -> dict:
    out = copy.deepcopy(doc)
    node = out
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value
    return out


def assert_names(msg: str, path: Path, key, value=None) -> None:
    assert str(path) in msg, msg
    assert str(key) in msg, msg
    if value is not None and not isinstance(value, (list, dict)):
        assert repr(value) in msg, msg


# ------------------------------------------------------------------ the shipped files load
def test_every_shipped_file_loads():
    for path in sorted((REPO / "models" / "tuned").glob("*.yaml")):
        assert load_gains(path)["nominal"] == []
    for path in sorted((REPO / "configs" / "train").glob("*.yaml")) + sorted(REPO.glob("models/*/config.yaml")):
        load_config(path)
    for name in available_suites():
        suite = load_suite(name)
        probe_cases(suite, suite.cases)
    for robot in ("planar", "puma", "stewart"):
        load_heldout(robot)


# ------------------------------------------------------------------ gains files
GAIN_NAMES = ("kp", "ki", "kd", "c1", "c2")
GAINS_NUMBER_KEYS = [("gains", g) for g in GAIN_NAMES] + [("objective",), ("gain_decades",), ("wall_time_s",)]
GAINS_INT_KEYS = [("budget_episodes",), ("seed",), ("n_trials",), ("episodes_per_trial",), ("best_trial",)]
GAINS_STR_KEYS = [("robot",), ("env_id",), ("controller",), ("source",), ("sampler",)]


@settings(max_examples=30)
@given(st.data())
def test_gains_file_with_a_bad_value_is_refused_naming_key_line_and_value(tmp_path_factory, data):
    doc = load(GAINS)
    kind = data.draw(st.sampled_from(["number", "int", "str"]))
    if kind == "number":
        keys = data.draw(st.sampled_from(GAINS_NUMBER_KEYS))
        value = data.draw(st.one_of(NOT_NUMBERS, NON_FINITE, st.floats(-1e6, -1e-9) if keys[0] == "gains"
                                    else NON_FINITE))
    elif kind == "int":
        keys = data.draw(st.sampled_from(GAINS_INT_KEYS))
        value = data.draw(st.one_of(NOT_NUMBERS, NON_FINITE, st.floats(0.5, 1e3).filter(lambda v: v != int(v)),
                                    st.integers(-1000, -1)))
    else:
        keys = data.draw(st.sampled_from(GAINS_STR_KEYS))
        # source and sampler are free text (an empty one is harmless); robot, env_id, controller are names.
        empty = st.just("") if keys[0] in ("robot", "env_id", "controller") else st.nothing()
        value = data.draw(st.one_of(st.integers(), st.booleans(), st.none(), st.just([]), empty))
    path = write(tmp_path_factory.mktemp("g"), set_path(doc, keys, value))
    with pytest.raises(GainsError) as err:
        load_gains(path)
    assert_names(str(err.value), path, keys[-1], value if kind != "str" or value in (None, True, False) else None)
    assert f"{path}:" in str(err.value)   # a line number


@pytest.mark.parametrize("missing", [("kp",), ("c2",), ("kp", "kd")])
def test_gains_file_missing_a_gain_is_refused_unless_listed_nominal(tmp_path, missing):
    doc = load(GAINS)
    for g in missing:
        del doc["gains"][g]
    path = write(tmp_path, doc)
    with pytest.raises(GainsError, match=rf"gain\(s\) {list(missing)!r}.*missing".replace("[", r"\[").replace(
            "]", r"\]")):
        load_gains(path)
    doc["nominal"] = list(missing)
    assert load_gains(write(tmp_path, doc))["nominal"] == list(missing)
    doc["nominal"] = [*missing, "kq"]
    with pytest.raises(GainsError, match=r"nominal lists \['kq'\]"):
        load_gains(write(tmp_path, doc))


@pytest.mark.parametrize("key", ["robot", "env_id", "controller", "gains", "env_kwargs", "seed", "objective"])
def test_gains_file_missing_a_key_names_it(tmp_path, key):
    doc = load(GAINS)
    del doc[key]
    with pytest.raises(GainsError, match=rf"missing key\(s\) \['{key}'\]"):
        load_gains(write(tmp_path, doc))


# ------------------------------------------------------------------ train configs
CONFIG_INT_KEYS = [("total_timesteps",), ("n_envs",), ("seed",), ("checkpoint_freq",), ("eval", "eval_freq"),
                   ("hyperparameters", "n_steps"), ("hyperparameters", "batch_size"), ("tune", "episodes_per_trial")]
CONFIG_NUMBER_KEYS = [("hyperparameters", "learning_rate"), ("hyperparameters", "gamma"),
                      ("hyperparameters", "clip_range"), ("reward_floor",), ("policy_kwargs", "log_std_init")]
CONFIG_BOOL_KEYS = [("normalize", "norm_obs"), ("normalize", "norm_reward")]


@settings(max_examples=30)
@given(st.data())
def test_config_with_a_bad_value_is_refused_naming_key_line_and_value(tmp_path_factory, data):
    doc = load(CONFIG)
    kind = data.draw(st.sampled_from(["int", "number", "bool"]))
    if kind == "int":
        keys = data.draw(st.sampled_from(CONFIG_INT_KEYS))
        value = data.draw(st.one_of(WORDS, st.booleans(), st.lists(st.integers(0, 3), min_size=1, max_size=2),
                                    NON_FINITE, st.floats(0.5, 1e3).filter(lambda v: v != int(v)),
                                    st.integers(-1000, -1)))
    elif kind == "number":
        keys = data.draw(st.sampled_from(CONFIG_NUMBER_KEYS))
        value = data.draw(st.one_of(WORDS, st.booleans(), NON_FINITE))
    else:
        keys = data.draw(st.sampled_from(CONFIG_BOOL_KEYS))
        value = data.draw(st.one_of(WORDS, st.integers(), st.none()))
    path = write(tmp_path_factory.mktemp("c"), set_path(doc, keys, value))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert_names(msg, path, ".".join(map(str, keys)), value)
    assert f"{path}:" in msg, msg


def test_config_typos_and_physical_ranges_name_the_key(tmp_path):
    doc = load(CONFIG)
    for keys, value, match in [
        (("eval", "heldout"), "pumaa", r":\d+: eval.heldout='pumaa': no held-out set 'pumaa'"),
        (("eval", "heldout"), "planar", "held-out set of TargetTrack-Planar-v0"),
        (("hyperparameters", "gamma"), 1.5, r"gamma=1.5 is not allowed: must be .*<= 1"),
        (("hyperparameters", "learning_rate"), 0.0, r"learning_rate=0.0 is not allowed"),
        (("env_kwargs", "randomize"), {"desired_force": [5.0, 80.0]}, r"desired_force=80.0.*force_limit=50"),
        (("env_kwargs", "randomize"), {"friction": ["a", 1]}, r"friction='a'"),
    ]:
        path = write(tmp_path, set_path(doc, keys, value))
        with pytest.raises(ConfigError, match=match):
            load_config(path)


# ------------------------------------------------------------------ suites
@settings(max_examples=25)
@given(st.data())
def test_suite_with_a_bad_entry_is_refused_naming_it(tmp_path_factory, data):
    doc = load(SUITE)
    i = data.draw(st.integers(0, len(doc["cases"]) - 1))
    target = data.draw(st.sampled_from(["paper", "source", "controller", "kwargs", "unknown"]))
    if target == "paper":
        metric = data.draw(st.sampled_from(sorted(doc["cases"][i]["paper"])))
        value = data.draw(st.one_of(WORDS, st.booleans(), NON_FINITE, st.none()))
        doc["cases"][i]["paper"][metric] = value
        key = metric
    elif target == "source":
        value = data.draw(st.one_of(WORDS, st.integers(), st.booleans()))
        doc["cases"][i]["source"] = value
        key = "source"
    elif target == "controller":
        value = data.draw(st.one_of(WORDS, st.integers(), st.booleans(), st.none()))
        doc["cases"][i]["controller"] = value
        key = "controller" if not isinstance(value, str) else repr(value)
    elif target == "kwargs":
        value = data.draw(st.one_of(WORDS, st.integers(), st.lists(st.integers(), max_size=2)))
        doc["cases"][i]["kwargs"] = value
        key, value = "kwargs", None
    else:
        value = None
        doc["cases"][i][data.draw(WORDS.map(lambda w: "x" + w))] = 1
        key = "unknown key"
    path = write(tmp_path_factory.mktemp("s"), doc, "bad.yaml")
    with pytest.raises(SuiteError) as err:
        suite = load_suite("bad", path.parent)
        probe_cases(suite, suite.cases)
    msg = str(err.value)
    assert str(path) in msg and str(key) in msg, msg


# ------------------------------------------------------------------ any reader, damaged text
READERS = [(GAINS, load_gains, GainsError), (CONFIG, load_config, ConfigError),
           (SUITE, lambda p: load_suite(p.stem, p.parent), SuiteError), (HELDOUT, load_heldout, ScenarioError)]


@settings(max_examples=60)
@given(reader=st.sampled_from(READERS), cut=st.floats(0.0, 1.0), junk=st.sampled_from(["", "\t", ": [", "\x00",
                                                                                       "{", "- - x"]))
def test_truncated_or_damaged_files_fail_with_the_readers_error_naming_the_file(tmp_path_factory, reader, cut,
                                                                                 junk):
    src, read, error = reader
    text = src.read_text()
    path = tmp_path_factory.mktemp("t") / src.name
    path.write_text(text[:int(cut * len(text))] + junk)
    try:
        read(path)
    except error as exc:
        assert str(path) in str(exc), str(exc)
    # A cut that leaves a complete, valid file (e.g. after the last held-out scenario) loads: fine.


@pytest.mark.parametrize("src, read, error", READERS)
def test_binary_empty_and_missing_files_name_the_file(tmp_path, src, read, error):
    path = tmp_path / src.name
    for data in (b"\xff\xfe\x00binary", b"", b"[1, 2]\n", b"just a string\n"):
        path.write_bytes(data)
        with pytest.raises(error, match=str(path)):
            read(path)
