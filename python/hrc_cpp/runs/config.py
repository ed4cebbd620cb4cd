"""The run configuration of ``hrc run``: a TOML file, validated into a RunConfig.

A run has two phases per worker profile (paper 000 §VI.B): a *demonstration* phase, the
robot driven by a skilled operator, whose skeleton logs the cell model (SKTs, thresholds)
is fitted from; then an *evaluation* phase in ``mode``. With ``model_dir`` naming a fitted
model the demonstration phase is skipped.

.. code-block:: toml

    mode = "rule_based"         # operator | rule_based | training | after_learning
    learning_dir = ""           # LEARNING_DIR/PROFILE/teaching.journal; "": out_dir
    reteach = false             # after_learning keeps learning from feedback
    ask_margin = 0.0            # after_learning asks the worker below this value margin
    seed = 7                    # every task's seed derives from it
    lcm_url = "memq://"         # memq:// | tcpq://HOST:PORT | udpm://ADDR:PORT?ttl=0 | file://PATH
    task_time_limit_s = 300.0   # a task stops after this much simulated time [s]
    model_dir = ""              # a fitted cell model; empty: fit one from the demonstrations
    out_dir = "out/run"         # logs, pictures and the fitted model go here
    tick_us = 10000             # any other field of the C++ RunConfig, by its name
                                # (runtime.RunConfig.fields(): stop_when_finished, the
                                # rates, decision_period_s)

    [tasks]                     # tasks per profile and phase
    demonstration = 2
    evaluation = 2

    [[profiles]]                # a shipped profile by name ...
    name = "skilled"

    [[profiles]]                # ... or one derived from a shipped profile
    base = "average"
    name = "shaky"
    wrist_noise = 0.02
    dwell_ws1 = { median = 5.0 }   # nested tables are dotted keys: dwell_ws1.median

``profiles = ["skilled", "average"]`` is the short form. Relative paths are relative to
the working directory. Every error names the file, the key and what is allowed.
"""

from __future__ import annotations

import difflib
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from hrc_cpp import ModelError
from hrc_cpp._core import runtime as _runtime
from hrc_cpp._core import selection as _selection
from hrc_cpp._core import sim as _sim

MODES: tuple[str, ...] = _selection.RUN_MODES  # selection::Mode, in the order the study runs them
LEARNING_MODES: tuple[str, ...] = _selection.LEARNING_MODES
JOURNAL_NAME = "teaching.journal"
#: LCM's providers: in-process queue, TCP hub, UDP multicast, multicast over a range of
#: ports, log file.
URL_SCHEMES = ("memq", "tcpq", "udpm", "mpudpm", "file")
#: The providers that multicast: their ``ttl`` option says how far a packet goes.
MULTICAST_SCHEMES = ("udpm", "mpudpm")
#: The largest multicast TTL accepted: 0 keeps packets on the host (LCM's default), 1 on
#: the local network; above that they cross routers to anyone who joins the group, and LCM
#: has no authentication.
MAX_MULTICAST_TTL = 1
MAX_TASKS_PER_PHASE = 1000
MAX_TASK_TIME_LIMIT_S = 24 * 3600.0
#: Largest run configuration read [bytes]; /dev/zero is not one.
MAX_CONFIG_BYTES = 1 << 20

#: A profile name: one plain file-name component (logs go to OUT/NAME/), 1-64 characters.
PROFILE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot name a profile (its logs go to ``OUT/NAME/``), or None if it can:
    1-64 letters, digits, ``_``, ``.``, ``-``, starting with a letter or digit."""
    if PROFILE_NAME.fullmatch(name):
        return None
    return (
        f"{name!r} is not a plain folder name: use 1-64 letters, digits, '_', '.' or '-', "
        "starting with a letter or digit (no '/', no '..', no absolute path)"
    )


class ConfigError(ModelError):
    """A run configuration that cannot be used; the message names file, key and fix."""


def shipped_profiles() -> tuple[str, ...]:
    """Names of the simulated-worker profiles hrc ships, sorted (cpp/sim/profile.h)."""
    return tuple(sorted(_sim.profiles()))


def profile_keys() -> tuple[str, ...]:
    """The numeric fields a profile table may override (dotted for lognormals)."""
    any_profile = next(iter(_sim.profiles().values()))
    return tuple(sorted(any_profile.to_map()))


@dataclass(frozen=True)
class ProfileSpec:
    """One worker profile of a run: a shipped profile and the fields it overrides.

    Attributes
    ----------
    name : str
        Name in reports and log file names.
    base : str
        The shipped profile it starts from.
    overrides : dict of str to float
        Field key (``hand_speed``, ``dwell_ws1.median``) to value, in the field's unit.
    """

    name: str
    base: str
    overrides: dict[str, float] = field(default_factory=dict)

    def as_kv(self) -> dict[str, str]:
        """The key/value table hrc_cpp._core.sim.parse_profile takes."""
        kv = {"base": self.base, "name": self.name}
        kv.update({k: repr(float(v)) for k, v in self.overrides.items()})
        return kv


def task_seed(seed: int, profile_index: int, task_index: int) -> int:
    """The seed of one task of one worker (a profile of ``hrc run``, a subject of the
    study): distinct for every (worker, task), fixed by the run's ``seed``. (The worker's
    parameters are the person; the seed only picks the random draws of that task.)"""
    return (seed * 1_000_003 + profile_index * 10_007 + task_index) % (2**63)


@dataclass(frozen=True)
class RunConfig:
    """What ``hrc run`` does; see the module docstring for the TOML form.

    Attributes
    ----------
    profiles : list of ProfileSpec
        Simulated workers, each run for the tasks below.
    mode : str
        The robot in the evaluation phase: ``operator`` (the skilled-operator oracle) or
        ``rule_based`` (paper 000 §IV, before learning).
    seed : int
        Base seed; each task's seed derives from it, the profile index and the task index.
    demonstration_tasks, evaluation_tasks : int
        Tasks per profile in each phase [-].
    lcm_url : str
        LCM provider URL of the run's bus.
    task_time_limit_s : float
        A task ends after this much (simulated) time [s].
    model_dir : Path or None
        A fitted cell model; None fits one from the demonstration phase.
    learning_dir : Path or None
        Where each profile's teaching journal lives (``LEARNING_DIR/PROFILE/teaching.journal``):
        training appends to it, after_learning reads it; None: ``out_dir``.
    reteach : bool
        after_learning keeps learning from the worker's feedback (beyond paper 000 §V.C).
    ask_margin : float
        after_learning asks the worker when its two best values differ by less; 0 never.
    out_dir : Path
        Where logs, pictures and the fitted model are written.
    runtime : dict of str to Any
        Fields of the C++ RunConfig set by their own TOML keys (:func:`passthrough_keys`),
        given to every task as they are.
    source : str
        The file the configuration came from (for messages).
    """

    profiles: tuple[ProfileSpec, ...]
    mode: str = "rule_based"
    seed: int = 1
    demonstration_tasks: int = 2
    evaluation_tasks: int = 2
    lcm_url: str = "memq://"
    task_time_limit_s: float = 300.0
    model_dir: Path | None = None
    learning_dir: Path | None = None
    reteach: bool = False
    ask_margin: float = 0.0
    out_dir: Path = Path("out/run")
    source: str = "<config>"
    runtime: dict[str, Any] = field(default_factory=dict)

    def task_seed(self, profile_index: int, task_index: int) -> int:
        """The seed of one task of one profile's worker (:func:`task_seed`)."""
        return task_seed(self.seed, profile_index, task_index)

    def journal(self, profile: str, out_dir: Path | None = None) -> Path:
        """The teaching journal of one profile's worker."""
        base = self.learning_dir or out_dir or self.out_dir
        return Path(base) / profile / JOURNAL_NAME


_TOP_KEYS = (
    "mode",
    "seed",
    "lcm_url",
    "task_time_limit_s",
    "model_dir",
    "learning_dir",
    "reteach",
    "ask_margin",
    "out_dir",
    "tasks",
    "profiles",
)
_TASK_KEYS = ("demonstration", "evaluation")

#: How the TOML reaches the fields of the C++ RunConfig (hrc_cpp._core.runtime.RunConfig
#: .fields(), from cpp/runs/run_fields.h) that a study sets per task or checks itself:
#: field -> where its value comes from. Every other field is a top-level key of its own
#: name, checked by its bound type and the C++ validate() and passed to each task as it
#: is, so a new C++ field needs no edit here.
STUDY_RUN_FIELDS = {
    "profile": "profiles (each profile's base, name and overrides)",
    "seed": "seed (each task's seed derives from it)",
    "task_index": "tasks (the task's number among its profile's tasks)",
    "mode": "mode (demonstrations: operator)",
    "learning_path": "learning_dir (LEARNING_DIR/PROFILE/teaching.journal)",
    "reteach": "reteach",
    "ask_margin": "ask_margin",
    "lcm_url": "lcm_url",
    "duration_s": "task_time_limit_s",
    "model_dir": "model_dir (empty: fitted from the demonstrations)",
    "log_path": "out_dir (OUT/PROFILE/PHASE/task_NN.lcmlog)",
}


def run_fields() -> dict[str, dict[str, Any]]:
    """The C++ RunConfig's fields: name -> type, flag, doc, default."""
    return dict(_runtime.RunConfig.fields())


def passthrough_keys() -> tuple[str, ...]:
    """Top-level TOML keys that set a C++ RunConfig field of the same name directly."""
    return tuple(k for k in run_fields() if k not in STUDY_RUN_FIELDS)


_TOML_TYPES = {"bool": (bool,), "int": (int,), "float": (int, float), "str": (str,)}
_TYPE_NAMES = {"bool": "true or false", "int": "an integer", "float": "a number", "str": "a string"}


def _passthrough(source: str, data: dict[str, Any]) -> dict[str, Any]:
    """The passthrough keys of ``data``, type-checked, then range-checked by the C++
    RunConfig.validate() (on an operator run, which needs no model)."""
    fields = run_fields()
    out: dict[str, Any] = {}
    for k in passthrough_keys():
        if k not in data:
            continue
        v, want = data[k], fields[k]["type"]
        ok = isinstance(v, _TOML_TYPES.get(want, ())) and (
            want == "bool" or not isinstance(v, bool)
        )
        if not ok or (want == "float" and not math.isfinite(v)):
            raise _fail(
                source, k, f"must be {_TYPE_NAMES.get(want, want)} ({fields[k]['doc']}), got {v!r}"
            )
        out[k] = float(v) if want == "float" else v
    if out:
        rc = _runtime.RunConfig()
        rc.mode = "operator"
        for k, v in out.items():
            setattr(rc, k, v)
        try:
            rc.validate()
        except ValueError as e:  # ModelError / InputError naming the field
            raise _fail(source, ", ".join(out), str(e)) from None
    return out


def _fail(source: str, key: str, what: str) -> ConfigError:
    return ConfigError(f"{source}: {key}: {what}")


def _unknown(source: str, prefix: str, key: str, allowed: tuple[str, ...]) -> ConfigError:
    near = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    hint = f"did you mean '{near[0]}'? " if near else ""
    return _fail(source, prefix + key, f"unknown key; {hint}allowed: {', '.join(allowed)}")


def _int(source: str, key: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(source, key, f"must be an integer in [{lo}, {hi}], got {v!r}")
    if not lo <= v <= hi:
        raise _fail(source, key, f"must be in [{lo}, {hi}], got {v}")
    return v


def _str(source: str, key: str, v: Any) -> str:
    if not isinstance(v, str):
        raise _fail(source, key, f"must be a string, got {type(v).__name__} {v!r}")
    return v


def check_lcm_url(url: str, source: str = "<config>", key: str = "lcm_url") -> str:
    """Check an LCM URL before anything opens it.

    Parameters
    ----------
    url : str
        ``PROVIDER://TARGET?OPTIONS`` (LCM's form): PROVIDER one of ``URL_SCHEMES``;
        tcpq, udpm and mpudpm need TARGET ``HOST:PORT``, file a path; a multicast URL's
        ``ttl`` option, if given, must be 0 or 1 (``MAX_MULTICAST_TTL``).
    source, key : str
        Where the URL came from, for the message (``SOURCE: KEY: what``); an empty
        ``source`` leaves it out (a command-line option names itself).

    Returns
    -------
    str
        ``url``, unchanged.

    Raises
    ------
    ConfigError
        Saying what is wrong with ``url`` and what to give instead.
    """

    def fail(what: str) -> ConfigError:
        return ConfigError(f"{source}: {key}: {what}" if source else f"{key}: {what}")

    scheme, sep, rest = url.partition("://")
    if not sep or scheme not in URL_SCHEMES:
        raise fail(
            f"{url!r} is not an LCM URL: the scheme must be one of LCM's providers "
            f"{', '.join(s + '://' for s in URL_SCHEMES)} (e.g. memq://)"
        )
    target, _, query = rest.partition("?")  # as LCM splits it: at the first "?"
    if scheme in ("tcpq", *MULTICAST_SCHEMES):
        host, colon, port = target.rpartition(":")
        if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
            example = "127.0.0.1:7700" if scheme == "tcpq" else "239.255.76.67:7667?ttl=0"
            raise fail(
                f"{url!r}: {scheme}:// needs HOST:PORT with a port in 1..65535, "
                f"e.g. {scheme}://{example}"
            )
    if scheme == "file" and not target:
        raise fail(f"{url!r}: file:// needs a path, e.g. file:///tmp/run.lcmlog")
    if scheme in MULTICAST_SCHEMES:
        problem = multicast_ttl_problem(query)
        if problem:
            raise fail(f"{url!r}: {problem}")
    return url


def multicast_ttl_problem(query: str) -> str | None:
    """What is wrong with the ``ttl`` options of a multicast LCM URL's query (the part after
    "?"), or None: every ttl given counts, not just the last LCM keeps; LCM reads a ttl with
    strtol into a byte, so "256" would wrap to 0 and "-1" to 255: only plain digits up to
    ``MAX_MULTICAST_TTL`` are taken."""
    keep = (
        "give ttl=0 to keep packets on this host (LCM's default, also when ttl is left "
        "out) or ttl=1 to keep them on the local network"
    )
    for ttl in _url_options(query).get("ttl", []):
        if not re.fullmatch(r"[0-9]+", ttl):
            return f"ttl={ttl} is not a plain whole number: {keep}"
        if int(ttl) > MAX_MULTICAST_TTL:
            return (
                f"ttl={ttl} sends the cell's messages through routers beyond the local "
                f"network, to anyone who joins the group: {keep}"
            )
    return None


def _url_options(query: str) -> dict[str, list[str]]:
    """The options of an LCM URL's query (``a=1&b=2``, or with ","), each with every value
    given, in order (lcm.c's ``lcm_parse_url``)."""
    out: dict[str, list[str]] = {}
    for item in re.split("[,&]", query):
        name, _, value = item.partition("=")
        if name:
            out.setdefault(name, []).append(value)
    return out


def _flatten_profile(source: str, key: str, table: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict):
            for k2, v2 in _flatten_profile(source, f"{key}.{k}", v).items():
                out[f"{k}.{k2}"] = v2
        else:
            out[k] = v
    return out


def _profile(
    source: str, i: int, item: Any, shipped: tuple[str, ...], keys: tuple[str, ...]
) -> ProfileSpec:
    key = f"profiles[{i}]"
    if isinstance(item, str):
        item = {"name": item}
    if not isinstance(item, dict):
        raise _fail(
            source,
            key,
            "must be a profile name or a table with base / name and "
            f"fields to override, got {type(item).__name__} {item!r}",
        )
    flat = _flatten_profile(source, key, item)
    name = _str(source, f"{key}.name", flat.pop("name", flat.get("base", "")))
    base = _str(source, f"{key}.base", flat.pop("base", name))
    if not name:
        raise _fail(source, key, "needs a name (a shipped profile) or a base")
    problem = name_problem(name)
    if problem:
        raise _fail(source, f"{key}.name", problem)
    if base not in shipped:
        near = difflib.get_close_matches(base, shipped, n=1, cutoff=0.5)
        hint = f"did you mean '{near[0]}'? " if near else ""
        what = "base" if "base" in item else "name"
        raise _fail(
            source,
            f"{key}.{what}",
            f"unknown worker profile '{base}'; {hint}shipped profiles: "
            f"{', '.join(shipped)} (a new name needs base = one of them)",
        )
    overrides: dict[str, float] = {}
    for k, v in flat.items():
        if k not in keys:
            raise _unknown(source, f"{key}.", k, ("base", "name", *keys))
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise _fail(source, f"{key}.{k}", f"must be a finite number, got {v!r}")
        overrides[k] = float(v)
    spec = ProfileSpec(name=name, base=base, overrides=overrides)
    try:
        _sim.parse_profile(spec.as_kv())
    except ValueError as e:  # InputError / ModelError from the C++ validate()
        raise _fail(source, key, str(e)) from e
    return spec


def from_dict(data: dict[str, Any], source: str = "<config>") -> RunConfig:
    """Validate a parsed TOML table into a RunConfig; raises ConfigError."""
    allowed = (*_TOP_KEYS, *passthrough_keys())
    for k in data:
        if k not in allowed:
            raise _unknown(source, "", k, allowed)
    kw: dict[str, Any] = {"source": source, "runtime": _passthrough(source, data)}
    if "mode" in data:
        mode = _str(source, "mode", data["mode"])
        if mode not in MODES:
            raise _fail(source, "mode", f"{mode!r} is not a mode; use one of {', '.join(MODES)}")
        kw["mode"] = mode
    if "seed" in data:
        kw["seed"] = _int(source, "seed", data["seed"], 0, 2**63 - 1)
    if "lcm_url" in data:
        kw["lcm_url"] = check_lcm_url(_str(source, "lcm_url", data["lcm_url"]), source)
    if "task_time_limit_s" in data:
        v = data["task_time_limit_s"]
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not math.isfinite(v)
            or not 0 < v <= MAX_TASK_TIME_LIMIT_S
        ):
            raise _fail(
                source,
                "task_time_limit_s",
                f"must be a number of seconds in (0, {MAX_TASK_TIME_LIMIT_S:g}], got {v!r}",
            )
        kw["task_time_limit_s"] = float(v)
    if "model_dir" in data:
        md = _str(source, "model_dir", data["model_dir"])
        kw["model_dir"] = Path(md) if md else None
    if "learning_dir" in data:
        ld = _str(source, "learning_dir", data["learning_dir"])
        kw["learning_dir"] = Path(ld) if ld else None
    if "reteach" in data:
        if not isinstance(data["reteach"], bool):
            raise _fail(source, "reteach", f"must be true or false, got {data['reteach']!r}")
        kw["reteach"] = data["reteach"]
    if "ask_margin" in data:
        v = data["ask_margin"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v < math.inf:
            raise _fail(source, "ask_margin", f"must be a number >= 0 (0 never asks), got {v!r}")
        kw["ask_margin"] = float(v)
    if "out_dir" in data:
        od = _str(source, "out_dir", data["out_dir"])
        if not od:
            raise _fail(source, "out_dir", "must not be empty; give a directory")
        kw["out_dir"] = Path(od)
    tasks = data.get("tasks", {})
    if not isinstance(tasks, dict):
        raise _fail(source, "tasks", f"must be a table with {', '.join(_TASK_KEYS)}")
    for k, v in tasks.items():
        if k not in _TASK_KEYS:
            raise _unknown(source, "tasks.", k, _TASK_KEYS)
        kw[f"{k}_tasks"] = _int(source, f"tasks.{k}", v, 0, MAX_TASKS_PER_PHASE)
    profiles = data.get("profiles")
    if profiles is None:
        raise _fail(
            source,
            "profiles",
            'missing; list at least one worker profile, e.g. profiles = ["skilled"]',
        )
    if not isinstance(profiles, list) or not profiles:
        raise _fail(source, "profiles", "must be a non-empty list of profile names or tables")
    shipped, keys = shipped_profiles(), profile_keys()
    specs = tuple(_profile(source, i, p, shipped, keys) for i, p in enumerate(profiles))
    names = [s.name for s in specs]
    for n in names:
        if names.count(n) > 1:
            raise _fail(
                source,
                "profiles",
                f"profile name '{n}' appears twice; give each "
                "a distinct name (logs are named after it)",
            )
    kw["profiles"] = specs
    cfg = RunConfig(**kw)
    if cfg.model_dir is None and cfg.demonstration_tasks == 0 and cfg.mode != "operator":
        raise _fail(
            source,
            "tasks.demonstration",
            f"is 0 and model_dir is empty: {cfg.mode} needs a cell model; give "
            "model_dir or at least one demonstration task",
        )
    return cfg


def loads(text: str, source: str = "<string>") -> RunConfig:
    """Parse and validate TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{source}: not valid TOML: {e}") from e
    return from_dict(data, source)


def load(path: str | os.PathLike) -> RunConfig:
    """Read and validate a TOML run configuration file."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except OSError as e:
        raise ConfigError(f"{path}: cannot read the run configuration: {e.strerror}") from e
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(
            f"{path}: larger than {MAX_CONFIG_BYTES >> 10} kB, not a run configuration; "
            "give the TOML file"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text ({e}); give the TOML file") from None
    return loads(text, str(path))
