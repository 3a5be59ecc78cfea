"""The one config of training, evaluation and the search: TOML → validated dataclasses.

Every knob lives in ``training/configs/default.toml``; a table or key this module does not
know is an error naming it (a typo never silently falls back to a default). Env options are
the ``_core.TaskBatch`` config keys and are validated by building a batch. The resolved
config (defaults filled in, overrides applied) is written into each run directory as
``config.toml`` and loads back to the same `Config`.

    python -m training.config training/configs/default.toml   # validate and print resolved
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

#: The default config file.
DEFAULT_CONFIG = Path(__file__).with_name("configs") / "default.toml"


class ConfigError(ValueError):
    """A config value is unknown, of the wrong type or out of range (the message names it)."""


@dataclass
class RunConfig:
    """One PPO run."""

    name: str = "default"  # run directory: <runs_dir>/<name>
    runs_dir: str = "runs"
    seed: int = 0
    total_timesteps: int = 200_000  # env steps (all envs together)
    num_envs: int = 16
    torch_threads: int = 1  # torch.set_num_threads
    env_threads: int = 1  # threads of the Rust batch
    checkpoint_freq: int = 100_000  # env steps between checkpoints (0: none)
    progress_bar: bool = True
    device: str = "cpu"


@dataclass
class EnvConfig:
    """The environment: a registered id and its options (TaskBatch config keys)."""

    id: str = "StepladderImpulse-v0"
    max_episode_steps: int = 200  # truncation (decisions)
    options: dict[str, Any] = field(default_factory=dict)
    # "stepper": PPO learns a residual on the contact-switched decorator controller
    # (training.residual; decorator env, target action): θ3* = stepper's + residual_max · a.
    residual: str = ""
    residual_max: float = 0.2  # [rad]


@dataclass
class RewardConfig:
    """r = w_progress·Δs − w_energy·E_step/(M g) − w_fall·[failed] + w_alive (MODEL.md §5)."""

    w_progress: float = 1.0  # per metre of hip progress [1/m]
    w_energy: float = 1.0  # per metre of E/(M g) [1/m]
    w_fall: float = 1.0  # once, on a failure
    w_alive: float = 0.0  # per step survived


@dataclass
class PPOConfig:
    """stable_baselines3.PPO hyperparameters (names are SB3's)."""

    learning_rate: float = 3e-4
    n_steps: int = 128  # per env and rollout
    batch_size: int = 256
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float = 0.0  # 0: none
    log_std_init: float = -0.5
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    activation: str = "tanh"  # tanh | relu


@dataclass
class NormalizeConfig:
    """VecNormalize."""

    obs: bool = True
    reward: bool = True
    clip_obs: float = 10.0
    clip_reward: float = 10.0


@dataclass
class EvaluateConfig:
    """Deterministic rollouts on the closed-loop simulator and the gait detector."""

    episodes: int = 4
    steps: int = 400  # decisions per episode (may exceed max_episode_steps)
    seed: int = 12_345  # starting states of the evaluation episodes
    section: str = "auto"  # auto | touchdown | decision | cycle
    section_foot: str = "any"  # touchdown section: A | B | any
    period_max: int = 4
    tol: float = 1e-3  # period residual ‖x_{j+k} − x_j‖∞ [rad, rad/s, m/s]
    min_speed: float = 5e-3  # a periodic gait slower than this is standing [m/s]
    jacobian_eps: float = 1e-5  # finite-difference step of the return-map Jacobian (also at 10×)
    baselines: list[str] = field(default_factory=lambda: ["zero", "random"])


@dataclass
class VariantConfig:
    """One point of the search grid (unset fields: the base config's)."""

    name: str = ""
    env_id: str = ""  # "" → env.id
    options: dict[str, Any] = field(default_factory=dict)  # merged over env.options
    reward: dict[str, float] = field(default_factory=dict)  # merged over [reward]
    ppo: dict[str, Any] = field(default_factory=dict)  # merged over [ppo]
    evaluate: dict[str, Any] = field(default_factory=dict)  # merged over [evaluate]
    env: dict[str, Any] = field(default_factory=dict)  # over [env] (residual, residual_max)
    total_timesteps: int = 0  # 0 → search.total_timesteps
    max_episode_steps: int = 0  # 0 → env.max_episode_steps
    seeds: list[int] = field(default_factory=list)  # [] → search.seeds
    sweep: dict[str, list[Any]] = field(default_factory=dict)  # option → values (product)


@dataclass
class RayConfig:
    """The Ray Tune backend of the search (``--backend ray``, training/ray_backend.py)."""

    address: str = ""  # "" → start a local Ray instance; "auto" or "host:6379": a cluster
    num_cpus: int = 0  # local instance: CPUs it may use (0: search.parallel × cpus_per_trial)
    cpus_per_trial: int = 0  # thread budget of a trial (0: max(run.env_threads, torch_threads))
    storage_path: str = ""  # Tune's results ("": <out>/ray); a cluster: shared or cloud path
    temp_dir: str = "/tmp/ray_stepladder"  # local instance: Ray's session files and sockets
    asha: bool = True  # stop hopeless trials early (ASHA on the training net progress)
    grace_fraction: float = 0.25  # ASHA: no trial stops before this share of its env steps
    reduction_factor: float = 2.0  # ASHA: keep the best 1/reduction_factor at each rung


@dataclass
class SearchConfig:
    """The search for cyclic walking: variants × sweeps × seeds, each trained and evaluated."""

    name: str = "search"  # <runs_dir>/<name>/
    seeds: list[int] = field(default_factory=lambda: [0, 1])
    total_timesteps: int = 200_000  # per run unless the variant says otherwise
    parallel: int = 2  # runs at once (processes); each uses run.torch_threads threads
    budget_minutes: float = 20.0  # runs not started by then are skipped (reported)
    show_best: bool = True  # pictures of the best run
    variant: list[VariantConfig] = field(default_factory=list)
    ray: RayConfig = field(default_factory=RayConfig)  # --backend ray


@dataclass
class Config:
    run: RunConfig = field(default_factory=RunConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    normalize: NormalizeConfig = field(default_factory=NormalizeConfig)
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)
    search: SearchConfig = field(default_factory=SearchConfig)

    def task_options(self) -> dict[str, Any]:
        """The TaskBatch options of the env: env.options plus the reward weights."""
        return {**self.env.options, **dataclasses.asdict(self.reward)}

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_toml(self) -> str:
        return dump_toml(self.to_dict())

    def save(self, path: str | Path) -> None:
        Path(path).write_text("# resolved config (training/config.py)\n" + self.to_toml())

    def replace(self, **sections: dict[str, Any]) -> Config:
        """A copy with keys of sections replaced, e.g. ``replace(run={"seed": 3})``."""
        d = copy.deepcopy(self.to_dict())
        for sec, values in sections.items():
            if sec not in d:
                raise ConfigError(f"unknown config table [{sec}]")
            for k, v in values.items():
                if k not in d[sec]:
                    raise ConfigError(f"unknown config key `{sec}.{k}`")
                d[sec][k] = v
        return from_dict(d)


# --- loading and validation ----------------------------------------------------------------


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp, where: str) -> Any:
    """`value` checked (and int → float widened) against the annotation `tp`."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        for alt in typing.get_args(tp):
            try:
                return _coerce(value, alt, where)
            except ConfigError:
                continue
        raise ConfigError(f"config `{where}`: {value!r} is not {tp}")
    if origin is list:
        if not isinstance(value, list):
            raise ConfigError(f"config `{where}` must be a list, got {value!r}")
        (item,) = typing.get_args(tp) or (Any,)
        if dataclasses.is_dataclass(item):
            return [_build(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
        return [_coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"config `{where}` must be a table, got {value!r}")
        _, vt = typing.get_args(tp) or (str, Any)
        return {str(k): _coerce(v, vt, f"{where}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"config `{where}` must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"config `{where}` must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"config `{where}` must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"config `{where}` must be finite, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"config `{where}` must be a string, got {value!r}")
        return value
    raise ConfigError(f"config `{where}`: unsupported type {_type_name(tp)}")


def _build(cls, values: Any, where: str):
    if not isinstance(values, dict):
        raise ConfigError(f"config [{where}] must be a table, got {values!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = [k for k in values if k not in names]
    if unknown:
        raise ConfigError(f"unknown config key `{where}.{unknown[0]}`; keys of [{where}] are "
                          f"{', '.join(names)}")
    kwargs = {k: _coerce(v, hints[k], f"{where}.{k}") for k, v in values.items()}
    return cls(**kwargs)


def from_dict(d: dict[str, Any]) -> Config:
    """A validated `Config` from a TOML-shaped dict (missing keys: defaults)."""
    hints = typing.get_type_hints(Config)
    names = [f.name for f in dataclasses.fields(Config)]
    unknown = [k for k in d if k not in names]
    if unknown:
        raise ConfigError(f"unknown config table [{unknown[0]}]; tables are {', '.join(names)}")
    cfg = Config(**{k: _build(hints[k], v, k) for k, v in d.items()})
    validate(cfg)
    return cfg


def load(path: str | Path | None = None, overrides: list[str] | None = None) -> Config:
    """Reads a TOML config (default: `DEFAULT_CONFIG`) and applies ``table.key=value``
    overrides (values in TOML syntax, e.g. ``run.seed=3``, ``env.id="CompassGait-v0"``)."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    try:
        d = tomllib.loads(path.read_text())
    except FileNotFoundError as e:
        raise ConfigError(f"config file {path} does not exist") from e
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"config file {path}: {e}") from e
    for item in overrides or []:
        key, sep, raw = item.partition("=")
        if not sep or "." not in key:
            raise ConfigError(f"override {item!r} must look like table.key=value")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw  # a bare string
        node = d
        *parents, last = key.strip().split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return from_dict(d)


def _check(cond: bool, where: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"config `{where}` {msg}")


def validate(cfg: Config) -> None:
    """Ranges and cross-checks (the env options are checked by `validate_env`)."""
    r, p, e, s = cfg.run, cfg.ppo, cfg.evaluate, cfg.search
    _check(bool(r.name) and "/" not in r.name, "run.name", "must be a non-empty name")
    _check(r.total_timesteps > 0, "run.total_timesteps", "must be > 0")
    _check(r.num_envs >= 1, "run.num_envs", "must be >= 1")
    _check(r.torch_threads >= 1, "run.torch_threads", "must be >= 1")
    _check(r.env_threads >= 1, "run.env_threads", "must be >= 1")
    _check(r.checkpoint_freq >= 0, "run.checkpoint_freq", "must be >= 0")
    _check(cfg.env.max_episode_steps >= 1, "env.max_episode_steps", "must be >= 1")
    _check(cfg.env.residual in ("", "stepper"), "env.residual",
           f"must be '' or 'stepper', got {cfg.env.residual!r}")
    _check(cfg.env.residual_max > 0, "env.residual_max", "must be > 0 [rad]")
    _check(p.learning_rate > 0, "ppo.learning_rate", "must be > 0")
    _check(p.n_steps >= 2, "ppo.n_steps", "must be >= 2")
    _check(p.batch_size >= 2, "ppo.batch_size", "must be >= 2")
    _check((p.n_steps * r.num_envs) % p.batch_size == 0 or p.batch_size > p.n_steps * r.num_envs,
           "ppo.batch_size", f"should divide n_steps·num_envs = {p.n_steps * r.num_envs}")
    _check(p.n_epochs >= 1, "ppo.n_epochs", "must be >= 1")
    _check(0 < p.gamma <= 1, "ppo.gamma", "must be in (0, 1]")
    _check(0 <= p.gae_lambda <= 1, "ppo.gae_lambda", "must be in [0, 1]")
    _check(p.clip_range > 0, "ppo.clip_range", "must be > 0")
    _check(p.target_kl >= 0, "ppo.target_kl", "must be >= 0 (0: none)")
    _check(len(p.net_arch) >= 1 and all(n > 0 for n in p.net_arch), "ppo.net_arch",
           "must be a non-empty list of positive layer widths")
    _check(p.activation in ("tanh", "relu"), "ppo.activation", "must be 'tanh' or 'relu'")
    _check(e.episodes >= 1, "evaluate.episodes", "must be >= 1")
    _check(e.steps >= 1, "evaluate.steps", "must be >= 1")
    _check(e.section in ("auto", "touchdown", "decision", "cycle"), "evaluate.section",
           "must be 'auto', 'touchdown', 'decision' or 'cycle'")
    _check(e.section_foot in ("A", "B", "any"), "evaluate.section_foot", "must be A, B or any")
    _check(1 <= e.period_max <= 8, "evaluate.period_max", "must be in [1, 8]")
    _check(e.tol > 0, "evaluate.tol", "must be > 0")
    _check(e.jacobian_eps > 0, "evaluate.jacobian_eps", "must be > 0")
    for b in e.baselines:
        _check(b in BASELINES, "evaluate.baselines", f"entries are {', '.join(BASELINES)}: {b!r}")
    _check(s.parallel >= 1, "search.parallel", "must be >= 1")
    _check(s.total_timesteps > 0, "search.total_timesteps", "must be > 0")
    _check(s.budget_minutes > 0, "search.budget_minutes", "must be > 0")
    _check(s.ray.num_cpus >= 0, "search.ray.num_cpus", "must be >= 0 (0: automatic)")
    _check(s.ray.cpus_per_trial >= 0, "search.ray.cpus_per_trial", "must be >= 0 (0: automatic)")
    _check(0 < s.ray.grace_fraction <= 1, "search.ray.grace_fraction", "must be in (0, 1]")
    _check(s.ray.reduction_factor > 1, "search.ray.reduction_factor", "must be > 1")
    names = [v.name for v in s.variant]
    for i, v in enumerate(s.variant):
        _check(bool(v.name) and "/" not in v.name, f"search.variant[{i}].name",
               "must be a non-empty name")
        unknown = [k for k in v.ppo if k not in {f.name for f in dataclasses.fields(PPOConfig)}]
        _check(not unknown, f"search.variant[{i}].ppo", f"has unknown key {unknown[:1]}")
        unknown = [k for k in v.evaluate if k not in {f.name for f in dataclasses.fields(EvaluateConfig)}]
        _check(not unknown, f"search.variant[{i}].evaluate", f"has unknown key {unknown[:1]}")
        unknown = [k for k in v.env if k not in ("residual", "residual_max")]
        _check(not unknown, f"search.variant[{i}].env",
               f"has unknown key {unknown[:1]} (residual, residual_max)")
        unknown = [k for k in v.reward if k not in
                   {f.name for f in dataclasses.fields(RewardConfig)}]
        _check(not unknown, f"search.variant[{i}].reward", f"has unknown key {unknown[:1]}")
        for k, vals in v.sweep.items():
            _check(isinstance(vals, list) and len(vals) >= 1, f"search.variant[{i}].sweep.{k}",
                   "must be a non-empty list")
    _check(len(set(names)) == len(names), "search.variant", "names must be unique")


#: The evaluator's baselines (training.evaluate.baseline_policies).
BASELINES = ("zero", "random", "feedback", "optimal", "stepper", "periodic")


def validate_env(cfg: Config) -> dict[str, Any]:
    """Builds one TaskBatch from the env options: the resolved task config, or a
    ConfigError naming the bad option."""
    import gymnasium

    from training.envs import resolved_task_config

    try:
        return resolved_task_config(cfg.env.id, cfg.task_options())
    except gymnasium.error.Error as err:
        raise ConfigError(f"config `env.id`: {err}") from err
    except (ValueError, TypeError) as err:
        raise ConfigError(f"config [env] ({cfg.env.id}): {err}") from err


# --- TOML output ---------------------------------------------------------------------------


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _toml_value(k)


def dump_toml(d: dict[str, Any], prefix: str = "") -> str:
    """A nested dict as TOML: scalars and lists first, then sub-tables, then arrays of tables
    (a list of dicts), recursively."""
    lines: list[str] = []
    scalars = {k: v for k, v in d.items() if not isinstance(v, dict)
               and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
    tables = {k: v for k, v in d.items() if isinstance(v, dict)}
    arrays = {k: v for k, v in d.items() if k not in scalars and k not in tables}
    for k, v in scalars.items():
        lines.append(f"{_key(k)} = {_toml_value(v)}")
    for k, v in tables.items():
        name = f"{prefix}{_key(k)}"
        lines.append(f"\n[{name}]")
        body = dump_toml(v, name + ".")
        if body:
            lines.append(body)
    for k, v in arrays.items():
        name = f"{prefix}{_key(k)}"
        for item in v:
            lines.append(f"\n[[{name}]]")
            body = dump_toml(item, name + ".")
            if body:
                lines.append(body)
    return "\n".join(lines).strip("\n") + ("\n" if not prefix else "")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m training.config",
                                     description="Validate a config and print it resolved.")
    parser.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG))
    parser.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE",
                        help="override a value (TOML syntax), repeatable")
    args = parser.parse_args(argv)
    cfg = load(args.config, args.set)
    validate_env(cfg)
    print(cfg.to_toml())


if __name__ == "__main__":
    main()
