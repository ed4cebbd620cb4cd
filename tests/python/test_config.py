"""Run configuration: known-good files, then each kind of bad input and its message."""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from hrc_cpp import ModelError
from hrc_cpp.runs import config

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_minimal_defaults():
    cfg = config.loads('profiles = ["skilled"]')
    assert cfg.mode == "rule_based"
    assert cfg.lcm_url == "memq://"
    assert cfg.model_dir is None
    assert cfg.profiles == (config.ProfileSpec("skilled", "skilled", {}),)


def test_full_file_round_trip(tmp_path):
    p = tmp_path / "run.toml"
    p.write_text(
        """
mode = "operator"
seed = 42
lcm_url = "tcpq://127.0.0.1:7700"
task_time_limit_s = 120
model_dir = "m"
out_dir = "o"
[tasks]
demonstration = 3
evaluation = 0
[[profiles]]
name = "average"
[[profiles]]
base = "average"
name = "shaky"
wrist_noise = 0.02
dwell_ws1 = { median = 5.0 }
"""
    )
    cfg = config.load(p)
    assert (cfg.mode, cfg.seed, cfg.demonstration_tasks, cfg.evaluation_tasks) == (
        "operator",
        42,
        3,
        0,
    )
    assert cfg.task_time_limit_s == 120.0
    assert cfg.model_dir == Path("m") and cfg.out_dir == Path("o")
    shaky = cfg.profiles[1]
    assert (shaky.name, shaky.base) == ("shaky", "average")
    assert shaky.overrides == {"wrist_noise": 0.02, "dwell_ws1.median": 5.0}
    assert shaky.as_kv()["dwell_ws1.median"] == "5.0"
    assert cfg.source == str(p)


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_examples_validate(path):
    cfg = config.load(path)
    assert cfg.profiles


def test_examples_exist():
    assert len(list(EXAMPLES.glob("*.toml"))) >= 2


def _err(text: str) -> str:
    with pytest.raises(config.ConfigError) as e:
        config.loads(text, "cfg.toml")
    assert isinstance(e.value, ModelError) and isinstance(e.value, ValueError)
    return str(e.value)


def test_unknown_top_key_names_nearest():
    msg = _err('profiles = ["skilled"]\nmodee = "operator"')
    assert msg.startswith("cfg.toml: modee: unknown key; did you mean 'mode'?")
    assert "allowed: mode, seed" in msg


def test_unknown_task_key():
    msg = _err('profiles = ["skilled"]\n[tasks]\ndemonstraton = 2')
    assert "tasks.demonstraton" in msg and "did you mean 'demonstration'" in msg


def test_unknown_profile_field():
    msg = _err('[[profiles]]\nname = "average"\nhand_sped = 1.0')
    assert "profiles[0].hand_sped" in msg and "did you mean 'hand_speed'" in msg


def test_unknown_profile_nested_field():
    msg = _err('[[profiles]]\nname = "average"\ndwell_ws1 = { medain = 1.0 }')
    assert "profiles[0].dwell_ws1.medain" in msg and "dwell_ws1.median" in msg


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ('profiles = ["skilled"]\nseed = "7"', "seed", "integer"),
        ('profiles = ["skilled"]\nseed = 1.5', "seed", "integer"),
        ('profiles = ["skilled"]\nseed = -1', "seed", "in [0,"),
        ('profiles = ["skilled"]\nseed = true', "seed", "integer"),
        ('profiles = ["skilled"]\nmode = 3', "mode", "string"),
        ('profiles = ["skilled"]\ntask_time_limit_s = "long"', "task_time_limit_s", "seconds"),
        ('profiles = ["skilled"]\ntask_time_limit_s = 0', "task_time_limit_s", "seconds"),
        ('profiles = ["skilled"]\ntask_time_limit_s = nan', "task_time_limit_s", "seconds"),
        ('profiles = ["skilled"]\ntask_time_limit_s = inf', "task_time_limit_s", "seconds"),
        ('profiles = ["skilled"]\n[tasks]\nevaluation = 2.5', "tasks.evaluation", "integer"),
        ('profiles = ["skilled"]\n[tasks]\nevaluation = 1001', "tasks.evaluation", "[0, 1000]"),
        ('profiles = ["skilled"]\ntasks = 3', "tasks", "table"),
        ('profiles = "skilled"', "profiles", "list"),
        ("profiles = []", "profiles", "non-empty"),
        ("profiles = [3]", "profiles[0]", "profile name or a table"),
        (
            '[[profiles]]\nname = "average"\nwrist_noise = "high"',
            "profiles[0].wrist_noise",
            "finite number",
        ),
        (
            '[[profiles]]\nname = "average"\nwrist_noise = nan',
            "profiles[0].wrist_noise",
            "finite number",
        ),
        ('profiles = ["skilled"]\nout_dir = ""', "out_dir", "empty"),
        ('profiles = ["skilled"]\nmodel_dir = 5', "model_dir", "string"),
    ],
)
def test_bad_types_and_values(text, key, words):
    msg = _err(text)
    assert msg.startswith(f"cfg.toml: {key}: "), msg
    assert words in msg


def test_missing_profiles():
    assert "profiles: missing" in _err('mode = "operator"')


def test_bad_mode():
    msg = _err('profiles = ["skilled"]\nmode = "after-learning"')
    assert (
        "mode: 'after-learning' is not a mode; use one of operator, rule_based, training, "
        "after_learning" in msg
    )


def test_learning_keys():
    cfg = config.loads(
        'profiles = ["skilled"]\nmode = "after_learning"\nlearning_dir = "out/x"\n'
        "reteach = true\nask_margin = 0.5\n"
    )
    assert cfg.mode == "after_learning" and cfg.reteach and cfg.ask_margin == 0.5
    assert cfg.journal("skilled") == Path("out/x/skilled/teaching.journal")
    assert "ask_margin" in _err('profiles = ["skilled"]\nask_margin = -1')
    assert "reteach" in _err('profiles = ["skilled"]\nreteach = 1')


def test_bad_profile_name_suggests():
    msg = _err('profiles = ["skiled"]')
    assert "profiles[0].name: unknown worker profile 'skiled'; did you mean 'skilled'?" in msg
    for name in config.shipped_profiles():
        assert name in msg


def test_new_profile_name_needs_base():
    msg = _err('[[profiles]]\nname = "mine"\nhand_speed = 0.5')
    assert "unknown worker profile 'mine'" in msg and "base =" in msg


def test_bad_base():
    assert "profiles[0].base: unknown worker profile 'quick'" in _err(
        '[[profiles]]\nbase = "quick"\nname = "x"'
    )


def test_duplicate_profile_names():
    assert "appears twice" in _err('profiles = ["skilled", "skilled"]')


def test_rule_based_needs_model_or_demonstrations():
    msg = _err('profiles = ["skilled"]\n[tasks]\ndemonstration = 0')
    assert "tasks.demonstration" in msg and "model_dir" in msg
    config.loads('profiles = ["skilled"]\nmodel_dir = "m"\n[tasks]\ndemonstration = 0')


@pytest.mark.parametrize(
    "url",
    [
        "memq://",
        "tcpq://127.0.0.1:7700",
        "file:///tmp/x.lcmlog?mode=w",
        "file:///tmp/x.lcmlog?mode=r",
    ],
)
def test_good_urls(url):
    assert config.loads(f'profiles = ["skilled"]\nlcm_url = "{url}"').lcm_url == url


@pytest.mark.parametrize(
    "url",
    [
        "http://127.0.0.1:80",
        "memq",
        "tcp://127.0.0.1:7700",
        "tcpq://127.0.0.1",
        "tcpq://:7700",
        "tcpq://127.0.0.1:0",
        "tcpq://127.0.0.1:70000",
        "file://",
        "",
    ],
)
def test_bad_urls(url):
    msg = _err(f'profiles = ["skilled"]\nlcm_url = "{url}"')
    assert msg.startswith("cfg.toml: lcm_url: ")


@pytest.mark.parametrize("url", ["http://127.0.0.1:80", "udp://127.0.0.1:7667", "memq"])
def test_a_url_of_no_lcm_provider_lists_them(url):
    msg = _err(f'profiles = ["skilled"]\nlcm_url = "{url}"')
    assert ", ".join(s + "://" for s in config.URL_SCHEMES) in msg, msg


# The multicast providers' checks, without a multicast URL in the tests (house rule: tests
# use memq://, file:// or tcpq:// on 127.0.0.1; these only parse strings, never open one).
@pytest.mark.parametrize("query", ["", "ttl=0", "ttl=1&recv_buf_size=2097152", "ttl=0,nports=4"])
def test_multicast_ttls_that_stay_on_the_host_or_network(query):
    assert config.multicast_ttl_problem(query) is None


@pytest.mark.parametrize(
    "query",
    [
        "ttl=255",
        "ttl=2",
        "ttl=256",  # LCM stores a byte: 256 would wrap to 0
        "ttl=0&ttl=32",  # every ttl counts, not the first
        "recv_buf_size=1,ttl=64",
    ],
)
def test_multicast_beyond_the_local_network_refused(query):
    msg = config.multicast_ttl_problem(query)
    assert msg is not None and msg.startswith("ttl=") and "through routers" in msg
    assert "ttl=0 to keep packets on this host (LCM's default" in msg
    assert "ttl=1 to keep them on the local network" in msg


@pytest.mark.parametrize("ttl", ["-1", "0x2", "1a", "", " 1", "\u00b9"])
def test_multicast_ttl_must_be_plain_digits(ttl):
    # LCM's strtol reads "-1" as 255 (into a byte), "0x2" as 2 and "1a" as 1.
    msg = config.multicast_ttl_problem(f"ttl={ttl}")
    assert msg is not None and msg.startswith(f"ttl={ttl} is not a plain whole number: give ttl=0")


@pytest.mark.parametrize("scheme", config.MULTICAST_SCHEMES)
def test_every_multicast_provider_is_checked_for_its_ttl_and_address(scheme, monkeypatch):
    monkeypatch.setattr(config, "multicast_ttl_problem", lambda q: f"seen {q}")
    with pytest.raises(config.ConfigError, match=r"'.*\?ttl=9': seen ttl=9$"):
        config.check_lcm_url(f"{scheme}://127.0.0.1:7667?ttl=9", "study", "lcm_url")
    with pytest.raises(config.ConfigError, match="HOST:PORT"):
        config.check_lcm_url(f"{scheme}://127.0.0.1", "study", "lcm_url")


def test_lcm_url_message_without_source():
    # A command-line option names itself: "hrc view: error: --lcm-url: ..."
    with pytest.raises(config.ConfigError) as e:
        config.check_lcm_url("tcpq://127.0.0.1", "", "--lcm-url")
    assert str(e.value).startswith("--lcm-url: 'tcpq://127.0.0.1': tcpq:// needs HOST:PORT")


def test_not_toml():
    assert "not valid TOML" in _err("profiles = [")


def test_missing_file(tmp_path):
    with pytest.raises(config.ConfigError, match="cannot read the run configuration"):
        config.load(tmp_path / "none.toml")


def test_task_seeds_distinct_and_fixed():
    cfg = config.loads('profiles = ["skilled", "average"]\nseed = 3')
    seeds = [cfg.task_seed(p, t) for p in range(20) for t in range(100)]
    assert len(set(seeds)) == len(seeds)
    again = config.loads('profiles = ["skilled"]\nseed = 3')
    assert seeds == [again.task_seed(p, t) for p in range(20) for t in range(100)]
    other = config.loads('profiles = ["skilled"]\nseed = 4')
    assert cfg.task_seed(0, 0) != other.task_seed(0, 0)


def test_shipped_profiles_and_keys_are_the_sims():
    # The names and fields of cpp/sim/profile.h, as config reads them from the binding.
    assert config.shipped_profiles() == (
        "average",
        "careless",
        "close_skts",
        "fast_reach",
        "late_error",
        "skilled",
        "slow",
        "small_skt",
    )
    keys = config.profile_keys()
    assert len(keys) == 24 + 2 * 9  # plain fields + (median, spread) of 9 lognormals
    assert {"hand_speed", "answer_prob", "dwell_ws1.median", "revise_delay.spread"} <= set(keys)


def test_random_unknown_keys_always_rejected():
    rng = random.Random(1234)
    alphabet = "abcdefghijklmnopqrstuvwxyz_"
    for _ in range(200):
        k = "".join(rng.choice(alphabet) for _ in range(rng.randint(1, 14)))
        if k in config._TOP_KEYS or k in config.passthrough_keys():
            continue
        with pytest.raises(config.ConfigError, match=f"{k}: unknown key"):
            config.from_dict({"profiles": ["skilled"], k: 1}, "r.toml")


def test_every_run_config_field_is_reachable_from_toml(tmp_path):
    """Each C++ RunConfig field gets a non-default value from some TOML key: the study's
    own keys (config.STUDY_RUN_FIELDS) or a key of the field's name."""
    from hrc_cpp._core import runtime
    from hrc_cpp.runs import study

    fields = runtime.RunConfig.fields()
    assert set(config.STUDY_RUN_FIELDS) <= set(fields)
    lines = [
        'mode = "training"',
        "seed = 7",
        'lcm_url = "tcpq://127.0.0.1:7700"',
        "task_time_limit_s = 42.0",
        f'model_dir = "{tmp_path / "m"}"',
        f'learning_dir = "{tmp_path / "learn"}"',
        "reteach = true",
        "ask_margin = 0.25",
        f'out_dir = "{tmp_path / "out"}"',
        'profiles = [{ base = "average", name = "p", wrist_noise = 0.02 }]',
    ]
    # Every other field by its own name: numbers doubled, bools flipped.
    passthrough = {}
    for name in config.passthrough_keys():
        f = fields[name]
        v = (not f["default"]) if f["type"] == "bool" else 2 * f["default"]
        passthrough[name] = v
        lines.append(f"{name} = {str(v).lower() if isinstance(v, bool) else repr(v)}")
    assert {"tick_us", "control_rate_hz", "stop_when_finished"} <= set(passthrough)
    cfg = config.loads("\n".join(lines), "all.toml")
    log = tmp_path / "out" / "p" / "evaluation" / "task_03.lcmlog"
    rc = study.task_run_config(cfg, cfg.profiles[0], 0, 3, cfg.mode, cfg.model_dir, log)
    for name, f in fields.items():
        assert getattr(rc, name) != f["default"], f"{name} is not reachable from the TOML"
    assert (rc.seed, rc.task_index) == (cfg.task_seed(0, 3), 3)
    assert rc.duration_s == 42.0 and rc.ask_margin == 0.25 and rc.reteach
    assert rc.learning_path == str(tmp_path / "learn" / "p" / "teaching.journal")
    assert rc.profile["wrist_noise"] == "0.02" and rc.log_path == str(log)
    for name, v in passthrough.items():
        assert getattr(rc, name) == v
    rc.validate()


@pytest.mark.parametrize(
    ("line", "words"),
    [
        ('tick_us = "fast"', "tick_us: must be an integer (lockstep tick [us]), got 'fast'"),
        ("stop_when_finished = 1", "stop_when_finished: must be true or false"),
        ("tick_us = 0", "tick_us must be in (0, 1000000]"),
        ("control_rate_hz = 300.0", "control_rate_hz must give a whole number"),
    ],
)
def test_runtime_keys_are_checked_by_type_and_by_the_cpp_validate(line, words):
    with pytest.raises(config.ConfigError) as e:
        config.loads(f'profiles = ["skilled"]\n{line}', "r.toml")
    assert words in str(e.value) and str(e.value).startswith("r.toml: ")
