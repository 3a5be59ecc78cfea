"""Bad input at every public entry point (issue 7, item 1).

Every entry point either works or raises a ValueError/TypeError whose message names the
offending argument; a rejected call leaves the state unchanged (bit-exact, compared through
``get_state()`` or the simulator's q, q̇, t). Arrays in any memory order are read in their
logical order (rust-numpy's ``as_slice`` would accept Fortran order as if it were C order:
the tests pin that the binding does not). Actions outside [−1, 1] are clipped (documented);
non-finite actions are rejected with ValueError. Hypothesis then throws random garbage at each
entry point and checks exactly that contract.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import stepladder_env
from stepladder_env import _core
from stepladder_env.analysis import identify

ERRORS = (ValueError, TypeError)
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def rejects(call: Any, name: str, *errors: type[BaseException]) -> BaseException:
    """`call()` raises one of `errors` (ValueError/TypeError by default) naming `name`."""
    with pytest.raises(errors or ERRORS) as info:
        call()
    assert name in str(info.value), f"error does not name {name!r}: {info.value!r}"
    return info.value


def stepped_batch(config: dict[str, Any] | None = None, n: int = 3, seed: int = 7) -> _core.TaskBatch:
    """A batch a few steps into its episodes (so its state is not the trivial reset one)."""
    b = _core.TaskBatch(config or {}, n, seed, 1)
    a = np.zeros((n, b.act_dim))
    a[:, 0] = 0.2
    for _ in range(3):
        b.step(a)
    return b


def sim_state(s: _core.Simulator) -> tuple[bytes, ...]:
    return (s.q.tobytes(), s.qd.tobytes(), s.t.tobytes(), str(s.mode).encode(), str(s.status).encode())


# -- TaskBatch.step ----------------------------------------------------------------------------

BAD_ACTIONS = [
    (np.full((3, 2), np.nan), ValueError),
    (np.array([[0.0, np.inf]] * 3), ValueError),
    (np.array([[0.0, -np.inf]] * 3), ValueError),
    (np.zeros((3, 3)), ValueError),
    (np.zeros((2, 2)), ValueError),
    (np.zeros(6), ValueError),
    (np.zeros((3, 2, 1)), ValueError),
    (np.zeros((3, 2), dtype=complex), TypeError),
    (np.zeros((3, 2), dtype=bool), TypeError),
    (np.array([["a", "b"]] * 3), TypeError),
    ("actions", TypeError),
    (None, TypeError),
    ([[0.0, object()]] * 3, TypeError),
]


@pytest.mark.parametrize(("actions", "error"), BAD_ACTIONS, ids=lambda v: type(v).__name__)
def test_bad_actions_raise_and_leave_state(actions: Any, error: type[Exception]) -> None:
    b = stepped_batch()
    before = b.get_state()
    rejects(lambda: b.step(actions), "actions", error)
    assert np.array_equal(b.get_state(), before)


def test_actions_in_any_memory_order_are_read_logically() -> None:
    """C, Fortran, strided, reversed, int and float32 inputs all step exactly like the
    equivalent C-contiguous float64 array."""
    rng = np.random.default_rng(1)
    base = rng.uniform(-1, 1, (5, 2))
    variants = {
        "fortran": np.asfortranarray(base),
        "strided": np.repeat(base, 2, axis=1)[:, ::2],
        "reversed": base[::-1][::-1],
        "transposed_view": np.ascontiguousarray(base.T).T,
        "list": base.tolist(),
    }
    ref = _core.TaskBatch({}, 5, 3, 1)
    ref.step(np.ascontiguousarray(base))
    for name, arr in variants.items():
        if isinstance(arr, np.ndarray):
            assert arr.shape == base.shape
        b = _core.TaskBatch({}, 5, 3, 1)
        b.step(arr)
        assert np.array_equal(b.get_state(), ref.get_state()), name
    # Integer and float32 actions: converted exactly.
    ints = np.array([[1, -1], [0, 1], [-1, 0], [1, 1], [0, 0]], dtype=np.int32)
    a, c = _core.TaskBatch({}, 5, 3, 1), _core.TaskBatch({}, 5, 3, 1)
    a.step(ints)
    c.step(ints.astype(np.float64))
    assert np.array_equal(a.get_state(), c.get_state())


def test_out_of_range_actions_are_clipped() -> None:
    big = np.array([[5.0, -7.0], [1e300, -1e300], [-3.0, 0.5]])
    clipped = np.clip(big, -1.0, 1.0)
    a, b = _core.TaskBatch({}, 3, 11, 1), _core.TaskBatch({}, 3, 11, 1)
    for _ in range(3):
        ra = a.step(big)
        rb = b.step(clipped)
        assert np.array_equal(ra[0], rb[0]) and np.array_equal(ra[1], rb[1])
    assert np.array_equal(a.get_state(), b.get_state())


# -- TaskBatch.reset ---------------------------------------------------------------------------

BAD_RESETS = [
    ({"seeds": [1.5, 2.5, 3.5]}, "seeds", TypeError),
    ({"seeds": np.array([1.0, 2.0, 3.0])}, "seeds", TypeError),
    ({"seeds": [-1, 0, 1]}, "seeds", ValueError),
    ({"seeds": [2**64, 0, 1]}, "seeds", ValueError),
    ({"seeds": [1, 2]}, "seeds", ValueError),
    ({"seeds": "abc"}, "seeds", TypeError),
    ({"mask": [1, 0, 1]}, "mask", TypeError),
    ({"mask": np.ones((3, 1), dtype=bool)}, "mask", ValueError),
    ({"mask": np.ones(4, dtype=bool)}, "mask", ValueError),
    ({"mask": np.ones(3, dtype=bool), "seeds": [0, 1]}, "seeds", ValueError),
]


@pytest.mark.parametrize(("kwargs", "name", "error"), BAD_RESETS)
def test_bad_reset_raises_and_leaves_state(kwargs: dict[str, Any], name: str, error: type) -> None:
    b = stepped_batch()
    before = b.get_state()
    rejects(lambda: b.reset(**kwargs), name, error)
    assert np.array_equal(b.get_state(), before)


def test_reset_mask_and_seeds_in_any_memory_order() -> None:
    seeds = np.array([[5, 9], [6, 8], [7, 7]], dtype=np.uint64)[:, 0]  # strided view
    mask = np.array([[True, False], [False, False], [True, False]])[:, 0]
    a, b = stepped_batch(), stepped_batch()
    a.reset(seeds, mask)
    b.reset(np.ascontiguousarray(seeds), np.ascontiguousarray(mask))
    assert np.array_equal(a.get_state(), b.get_state())
    # Unmasked rows untouched.
    assert np.array_equal(a.get_state()[1], stepped_batch().get_state()[1])


# -- TaskBatch.set_state -----------------------------------------------------------------------


def test_bad_snapshots_raise_and_leave_state() -> None:
    b = stepped_batch()
    before = b.get_state()
    other = _core.TaskBatch({}, 3, 99, 1).get_state()
    version_broken = other.copy()
    version_broken[1, 0] = 12345
    for bad, error in [
        (before.astype(np.int64), TypeError),
        (before.astype(np.float64), TypeError),
        (before.tolist(), TypeError),
        ("state", TypeError),
        (before[:2], ValueError),
        (before[:, :-1], ValueError),
        (np.ascontiguousarray(before.T), ValueError),
        (version_broken, ValueError),  # row 0 is fine: all or nothing
        (np.zeros_like(before), ValueError),
    ]:
        rejects(lambda bad=bad: b.set_state(bad), "state", error)
        assert np.array_equal(b.get_state(), before)


def test_snapshot_in_fortran_or_strided_order_restores_exactly() -> None:
    snap = stepped_batch(seed=21).get_state()
    wide = np.zeros((snap.shape[0], 2 * snap.shape[1]), dtype=np.uint64)
    wide[:, ::2] = snap
    for arr in (np.asfortranarray(snap), wide[:, ::2]):
        b = _core.TaskBatch({}, 3, 0, 1)
        b.set_state(arr)
        assert np.array_equal(b.get_state(), snap)


# -- TaskBatch config --------------------------------------------------------------------------

BAD_CONFIGS = [
    ({"bogus": 1}, "bogus"),
    ({1: 2}, "keys"),
    ({"control_dt": -1.0}, "control_dt"),
    ({"control_dt": 0.0}, "control_dt"),
    ({"control_dt": float("nan")}, "control_dt"),
    ({"control_dt": float("inf")}, "control_dt"),
    ({"control_dt": True}, "control_dt"),
    ({"control_dt": "0.05"}, "control_dt"),
    ({"impulse_max": -1.0}, "impulse_max"),
    ({"theta3_max": float("nan")}, "theta3_max"),
    ({"drive_omega": 0.0}, "drive_omega"),
    ({"accel_max": -1.0}, "accel_max"),
    ({"stance_half_angle": 2.0}, "stance_half_angle"),
    ({"reset_noise": -0.1}, "reset_noise"),
    ({"w_progress": float("inf")}, "w_progress"),
    ({"w_fall": float("nan")}, "w_fall"),
    ({"fall_height": 1.5}, "fall_height"),
    ({"actuation": "legs"}, "actuation"),
    ({"actuation": 3}, "actuation"),
    ({"init": "fly"}, "init"),
    ({"init": "goswami"}, "init"),  # needs gait compass
    ({"gait": "hop"}, "gait"),
    ({"contact": "glue"}, "contact"),
    ({"friction": "none"}, "friction"),
    ({"decorator_action": "torque"}, "decorator_action"),
    ({"integrator": "euler"}, "integrator"),
    ({"rtol": 0.0}, "rtol"),
    ({"atol": -1.0}, "atol"),
    ({"h_max": float("nan")}, "h_max"),
    ({"integrator": "rk4", "rk4_h": 0.0}, "rk4_h"),
    ({"integrator": "rk4", "rk4_h": 1e-300}, "rk4_h"),  # would never finish a step
    ({"h_max": 1e-300}, "h_max"),
    ({"integrator": "dop853", "rtol": -1e-8}, "rtol"),
    ({"integrator": "dop853", "h_max": 1e-300}, "h_max"),
    ({"control_dt": 1e300}, "control_dt"),  # one step would never end
    ({"max_events": 0}, "max_events"),
    ({"max_events": 2.5}, "max_events"),
    ({"max_events": 1e9}, "max_events"),
    ({"preset": "robot"}, "preset"),
    ({"preset": 3}, "preset"),
    ({"params": 3}, "params"),
    ({"params": {"mass": 1.0}}, "mass"),
    ({"params": {"m_leg": -1.0}}, "m_leg"),
    ({"params": {"m_leg": float("nan")}}, "m_leg"),
    ({"params": {"slope": 0.7}}, "slope"),
    ({"params": {"a": "x"}}, "`a`"),
    ({"actuation": "decorator", "params": {"m_torso": 0.0}}, "actuation"),
]


@pytest.mark.parametrize(("config", "name"), BAD_CONFIGS, ids=lambda v: str(v)[:40])
def test_bad_config_names_the_key(config: dict[Any, Any], name: str) -> None:
    rejects(lambda: _core.TaskBatch(config, 2, 0), name)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"num_envs": 0}, "num_envs"), ({"num_threads": 0}, "num_threads")],
)
def test_bad_batch_sizes(kwargs: dict[str, Any], name: str) -> None:
    rejects(lambda: _core.TaskBatch({}, **kwargs), name)


def test_negative_or_float_sizes_are_rejected() -> None:
    """Counts and seeds out of range are ValueErrors naming the argument; a float is a TypeError."""
    with pytest.raises(ValueError, match="num_envs"):
        _core.TaskBatch({}, -1)
    with pytest.raises(ValueError, match="num_envs"):
        _core.TaskBatch({}, 0)
    with pytest.raises(ValueError, match="seed"):
        _core.TaskBatch({}, 1, -1)
    with pytest.raises(ValueError, match="seed"):
        _core.TaskBatch({}, 1, 2**64)
    with pytest.raises(ValueError, match="num_threads"):
        _core.TaskBatch({}, 1, 0, 0)
    with pytest.raises(ValueError, match="num_envs"):
        _core.Simulator(_core.Params.preset("goswami"), num_envs=-3)
    with pytest.raises(ValueError, match="max_events"):
        _core.Simulator(_core.Params.preset("goswami"), max_events=0)
    with pytest.raises(TypeError):
        _core.TaskBatch({}, 2.5)


# -- Params ------------------------------------------------------------------------------------

BAD_PARAMS = [
    ({"a": float("nan")}, "a", ValueError),
    ({"a": -0.1}, "a", ValueError),
    ({"a": 0.0, "b": 0.0}, "b", ValueError),
    ({"a": 1e308, "b": 1e308}, "b", ValueError),  # l = a + b overflows
    ({"m_leg": 0.0}, "m_leg", ValueError),
    ({"m_leg": 1e308, "m_hip": 1e308}, "m_hip", ValueError),  # M overflows
    ({"i_leg": -1.0}, "i_leg", ValueError),
    ({"m_hip": float("-inf")}, "m_hip", ValueError),
    ({"m_torso": 1.0, "l_torso": 0.0, "i_torso": 0.0}, "i_torso", ValueError),
    ({"g": 0.0}, "g", ValueError),
    ({"slope": 0.5}, "slope", ValueError),
    ({"mu": -0.1}, "mu", ValueError),
    ({"mass": 1.0}, "mass", ValueError),
    ({"a": "0.5"}, "a", TypeError),
    ({"a": True}, "a", TypeError),
    ({"a": None}, "a", TypeError),
    ({"a": [0.5]}, "a", TypeError),
]


@pytest.mark.parametrize(("fields", "name", "error"), BAD_PARAMS, ids=lambda v: str(v)[:40])
def test_bad_params_name_the_field(fields: dict[str, Any], name: str, error: type) -> None:
    rejects(lambda: _core.Params(**fields), name, error)
    rejects(lambda: _core.Params.from_dict(fields), name, error)
    rejects(lambda: _core.Params.preset("goswami").replace(**fields), name, error)


def test_params_preset_names() -> None:
    rejects(lambda: _core.Params.preset("robot"), "preset")
    with pytest.raises(TypeError):
        _core.Params.preset(3)  # type: ignore[arg-type]
    rejects(lambda: _core.Params.from_dict({1: 2.0}), "names")


def test_params_accept_numpy_scalars() -> None:
    p = _core.Params(a=np.float32(0.5), b=np.int64(1), mu=np.float64(0.3))
    assert (p.a, p.b, p.mu) == (0.5, 1.0, 0.3)


# -- Simulator ---------------------------------------------------------------------------------

P = _core.Params()

BAD_SIMULATORS = [
    ({"num_envs": 0}, "num_envs"),
    ({"gait": "hop"}, "gait"),
    ({"contact": "glue"}, "contact"),
    ({"friction": "x"}, "friction"),
    ({"integrator": "euler"}, "integrator"),
    ({"rtol": 0.0}, "rtol"),
    ({"atol": float("nan")}, "atol"),
    ({"h_max": -1.0}, "h_max"),
    ({"integrator": "rk4", "rk4_h": float("inf")}, "rk4_h"),
    ({"num_threads": 0}, "num_threads"),
    ({"fall_height": 1.0}, "fall_height"),
    ({"fall_height": float("nan")}, "fall_height"),
    ({"max_events": 0}, "max_events"),
]


@pytest.mark.parametrize(("kwargs", "name"), BAD_SIMULATORS, ids=lambda v: str(v)[:30])
def test_bad_simulator_options(kwargs: dict[str, Any], name: str) -> None:
    rejects(lambda: _core.Simulator(P, **kwargs), name)


def test_bad_simulator_params() -> None:
    rejects(lambda: _core.Simulator("stepladder"), "params", TypeError)  # type: ignore[arg-type]
    rejects(lambda: _core.Simulator([P], num_envs=2), "params")
    rejects(lambda: _core.Simulator([P, "x"], num_envs=2), "params", TypeError)  # type: ignore[list-item]


def _sim() -> _core.Simulator:
    s = _core.Simulator(P, num_envs=2, max_events=64)
    s.set_decorator_target(np.array([0.3, -0.3]))
    s.advance(0.1)
    return s


Z = np.zeros((2, 5))
BAD_SIM_CALLS = [
    ("set_state", ("X", Z, Z), "mode", ValueError),
    ("set_state", (["A"], Z, Z), "mode", ValueError),
    ("set_state", (3, Z, Z), "mode", TypeError),
    ("set_state", ("A", np.zeros((2, 4)), Z), "q", ValueError),
    ("set_state", ("A", Z, np.zeros((3, 5))), "qd", ValueError),
    ("set_state", ("A", np.full((2, 5), np.nan), Z), "q", ValueError),
    ("set_state", ("A", Z, np.full((2, 5), np.inf)), "qd", ValueError),
    ("set_state", ("A", Z.astype(complex), Z), "q", TypeError),
    ("set_state", ("A", Z, Z, float("nan")), "t", ValueError),
    ("advance", (-1.0,), "duration", ValueError),
    ("advance", (float("nan"),), "duration", ValueError),
    ("advance", (float("inf"),), "duration", ValueError),
    ("advance", (1e300,), "duration", ValueError),  # would never return
    ("apply_hip_impulse", (np.zeros((2, 3)),), "P", ValueError),
    ("apply_hip_impulse", (np.full((2, 2), np.nan),), "P", ValueError),
    ("apply_hip_impulse", (np.zeros((2, 2), dtype=bool),), "P", TypeError),
    ("set_decorator_target", (np.zeros(3),), "target", ValueError),
    ("set_decorator_target", (np.array([np.nan, 0.0]),), "target", ValueError),
    ("set_decorator_target", (np.zeros(2), 0.0), "omega", ValueError),
    ("set_decorator_target", (np.zeros(2), float("nan")), "omega", ValueError),
    ("set_decorator_accel", (np.full(2, np.inf),), "accel", ValueError),
    ("set_decorator_accel", (np.zeros((2, 1)),), "accel", ValueError),
    (
        "set_decorator_fourier",
        (np.zeros(2), np.zeros((2, 9)), np.zeros((2, 9)), np.zeros((2, 9))),
        "amp",
        ValueError,
    ),
    (
        "set_decorator_fourier",
        (np.zeros(2), np.zeros((2, 2)), np.zeros((2, 3)), np.zeros((2, 2))),
        "omega",
        ValueError,
    ),
    (
        "set_decorator_fourier",
        (np.zeros(3), np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2))),
        "offset",
        ValueError,
    ),
    (
        "set_decorator_fourier",
        (np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2)), np.full((2, 2), np.nan)),
        "phase",
        ValueError,
    ),
]


@pytest.mark.parametrize(("method", "args", "name", "error"), BAD_SIM_CALLS, ids=lambda v: str(v)[:30])
def test_bad_simulator_calls_leave_state(method: str, args: tuple[Any, ...], name: str, error: type) -> None:
    s = _sim()
    before = sim_state(s)
    rejects(lambda: getattr(s, method)(*args), name, error)
    assert sim_state(s) == before
    # The rejected call left nothing half-applied: it continues like an untouched twin.
    twin = _sim()
    s.advance(0.1)
    twin.advance(0.1)
    assert sim_state(s) == sim_state(twin)


def test_simulator_arrays_in_fortran_order() -> None:
    rng = np.random.default_rng(4)
    q = np.zeros((2, 5))
    q[:, 2], q[:, 3] = [0.35, 0.3], [-0.35, -0.3]
    qd = rng.normal(0, 0.1, (2, 5))
    a, b = _core.Simulator(P, num_envs=2), _core.Simulator(P, num_envs=2)
    a.set_state("DS", q, qd)
    b.set_state("DS", np.asfortranarray(q), np.asfortranarray(qd))
    imp = np.array([[0.5, -0.2], [0.1, 0.3]])
    a.apply_hip_impulse(imp)
    b.apply_hip_impulse(np.asfortranarray(imp))
    amp = rng.uniform(0, 0.3, (2, 3))
    om = rng.uniform(1, 5, (2, 3))
    a.set_decorator_fourier(np.zeros(2), amp, om, np.zeros((2, 3)))
    b.set_decorator_fourier(
        np.zeros(2), np.asfortranarray(amp), np.asfortranarray(om), np.zeros((2, 3), order="F")
    )
    a.advance(0.2)
    b.advance(0.2)
    assert sim_state(a) == sim_state(b)


# -- Gymnasium entry points --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"bogus": 1}, "bogus"),
        ({"control_dt": -1.0}, "control_dt"),
        ({"params": {"mu": -1.0}}, "mu"),
        ({"params": {"nope": 1.0}}, "nope"),
        ({"num_threads": 0}, "num_threads"),
        ({"actuation": "wings"}, "actuation"),
    ],
)
def test_make_rejects_bad_kwargs(kwargs: dict[str, Any], name: str) -> None:
    for env_id in stepladder_env.ENV_IDS:
        rejects(lambda env_id=env_id: gym.make(env_id, **kwargs), name)
    rejects(lambda: gym.make_vec("StepladderImpulse-v0", num_envs=2, **kwargs), name)


def test_make_rejects_bad_render_mode() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium's own warning precedes our error
        rejects(lambda: gym.make("StepladderImpulse-v0", render_mode="x"), "render_mode")


@pytest.mark.parametrize(
    "action",
    [
        np.zeros(3),
        np.zeros((1, 2)),
        np.array([np.nan, 0.0]),
        np.array([0.0, np.inf]),
        np.array(["a", "b"]),
        None,
    ],
    ids=lambda v: repr(v)[:20],
)
def test_env_step_rejects_bad_actions_and_keeps_state(action: Any) -> None:
    env = gym.make("StepladderImpulse-v0")
    env.reset(seed=3)
    env.step(np.array([0.3, 0.0], dtype=np.float32))
    batch = env.unwrapped._batch
    before = batch.get_state()
    with pytest.raises(ERRORS) as info:
        env.step(action)
    assert "action" in str(info.value)
    assert np.array_equal(batch.get_state(), before)


def test_env_step_accepts_any_order_and_clips() -> None:
    runs = []
    for action in (
        np.array([5.0, -5.0]),
        np.array([[1.0, 9.0], [-1.0, 9.0]]).T[0],
        [1.0, -1.0],
        np.array([1, -1], dtype=np.int8),
        np.array([1.0, -1.0], dtype=np.float32),
    ):
        env = gym.make("StepladderImpulse-v0")
        env.reset(seed=3)
        runs.append([env.step(action)[0] for _ in range(3)])
    for r in runs[1:]:
        assert all(np.array_equal(x, y) for x, y in zip(r, runs[0]))


def test_reset_options_are_documented_unused() -> None:
    """`reset(options=...)` is accepted and unused (the env's docstring): garbage options
    change nothing. (The issue asks for unknown option names to raise; see the report.)"""
    env = gym.make("StepladderImpulse-v0")
    ref = env.reset(seed=5)[0]
    for options in ({"bogus": 1}, {}, None, {"seed": 9, "params": {"mu": -1}}):
        assert np.array_equal(env.reset(seed=5, options=options)[0], ref)


def test_vector_env_rejects_bad_actions_and_keeps_state() -> None:
    env = gym.make_vec("StepladderImpulse-v0", num_envs=3)
    env.reset(seed=1)
    batch = env.unwrapped._batch if hasattr(env.unwrapped, "_batch") else env._batch
    before = batch.get_state()
    for bad in (np.zeros((2, 2)), np.full((3, 2), np.nan), np.zeros((3, 2), dtype=complex)):
        with pytest.raises(ERRORS) as info:
            env.step(bad)
        assert "action" in str(info.value)
        assert np.array_equal(batch.get_state(), before)
    rejects(lambda: gym.make_vec("StepladderImpulse-v0", num_envs=0), "num_envs")


# -- Analysis CSV input ------------------------------------------------------------------------

GOOD_HEADER = "t," + identify.OBSERVATION_COLUMNS[0]

BAD_CSVS = [
    ("", "empty"),
    ("x,y\n1,2\n", "'t'"),
    (f"t,{identify.OBSERVATION_COLUMNS[0]},bogus\n0,1,2\n", "bogus"),
    ("t\n0\n1\n", "observation"),
    (f"t,{identify.OBSERVATION_COLUMNS[0]},{identify.OBSERVATION_COLUMNS[0]}\n0,1,1\n", "duplicate"),
    (f"{GOOD_HEADER}\n0,1\n1\n", "line 3"),
    (f"{GOOD_HEADER}\n0,abc\n", "not a number"),
    (f"{GOOD_HEADER}\n0,inf\n", "finite"),
    (f"{GOOD_HEADER}\n", "no data"),
    (f"{GOOD_HEADER}\n0,1\n,2\n", "missing"),
    (f"{GOOD_HEADER}\n1,1\n0,2\n", "increasing"),
    (f"{GOOD_HEADER}\n-1,1\n0,2\n", ">= 0"),
    (f"{GOOD_HEADER}\n0,\n1,nan\n", "missing"),
]


@pytest.mark.parametrize(("text", "needle"), BAD_CSVS, ids=lambda v: repr(v)[:25])
def test_bad_csv_raises_naming_the_problem(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "m.csv"
    path.write_text(text)
    err = rejects(lambda: identify.load_measurements(str(path)), needle, ValueError)
    assert str(path) in str(err)


def test_good_csv_loads(tmp_path: Path) -> None:
    path = tmp_path / "m.csv"
    path.write_text(f"{GOOD_HEADER}\n0,0.1\n0.5,\n1.0,nan\n1.5,0.2\n")
    m = identify.load_measurements(str(path))
    assert m.t.tolist() == [0.0, 0.5, 1.0, 1.5]
    assert np.isnan(m.columns[identify.OBSERVATION_COLUMNS[0]][1:3]).all()


# -- Hypothesis: random garbage at each entry point --------------------------------------------

floats_any = st.floats(allow_nan=True, allow_infinity=True, width=64)
garbage_scalar = st.one_of(
    floats_any,
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.none(),
    st.text(max_size=5),
    st.complex_numbers(allow_nan=True),
)
dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint8, np.bool_, np.complex128])
garbage_array = st.one_of(
    hnp.arrays(dtypes, hnp.array_shapes(min_dims=0, max_dims=3, max_side=4)),
    hnp.arrays(np.float64, st.sampled_from([(4, 2), (2, 4), (4, 1), (4, 2, 1)]), elements=floats_any),
    garbage_scalar,
    st.lists(garbage_scalar, max_size=5),
)
_FUZZ_BATCH = stepped_batch(n=4)
_FUZZ_STATE = _FUZZ_BATCH.get_state()


def _restore_fuzz_batch() -> _core.TaskBatch:
    _FUZZ_BATCH.set_state(_FUZZ_STATE)
    return _FUZZ_BATCH


@FUZZ
@given(actions=garbage_array, memory=st.sampled_from(["C", "F", "strided"]))
def test_fuzz_step(actions: Any, memory: str) -> None:
    b = _restore_fuzz_batch()
    if isinstance(actions, np.ndarray) and actions.ndim == 2:
        if memory == "F":
            actions = np.asfortranarray(actions)
        elif memory == "strided":
            actions = np.repeat(actions, 2, axis=0)[::2]
    arr = np.asarray(actions) if not isinstance(actions, list) or actions else None
    valid = (
        isinstance(arr, np.ndarray)
        and arr.shape == (4, 2)
        and arr.dtype.kind in "iuf"
        and np.isfinite(arr.astype(np.float64)).all()
    )
    if valid:
        b.step(actions)
        after = b.get_state()
        ref = _restore_fuzz_batch()
        ref.step(np.clip(np.ascontiguousarray(arr, dtype=np.float64), -1, 1))
        assert np.array_equal(ref.get_state(), after)
    else:
        rejects(lambda: b.step(actions), "actions")
        assert np.array_equal(b.get_state(), _FUZZ_STATE)


CONFIG_KEYS = list(_core.TaskBatch.default_config())


@FUZZ
@given(
    config=st.dictionaries(
        st.one_of(st.sampled_from(CONFIG_KEYS), st.text(max_size=6)),
        st.one_of(
            garbage_scalar,
            st.sampled_from(["impulse", "decorator", "compass", "rk4", "dop853", "stick"]),
            st.dictionaries(st.sampled_from([*_core.PARAM_FIELDS, "zz"]), garbage_scalar, max_size=3),
        ),
        max_size=3,
    )
)
def test_fuzz_task_config(config: dict[str, Any]) -> None:
    try:
        b = _core.TaskBatch(config, 1, 0, 1)
    except ERRORS as e:
        msg = str(e)
        nested = [k for v in config.values() if isinstance(v, dict) for k in v]
        assert (
            any(f"`{k}`" in msg or repr(k) in msg for k in [*config, *nested])
            or "params" in msg
            or any(f"`{f}`" in msg for f in _core.PARAM_FIELDS)
        ), f"{config!r} -> {msg}"
        return
    # Accepted: the batch steps without an exception and reports a clean status.
    out = b.step(np.zeros((1, b.act_dim)))
    assert out[3]["failure"][0] in (0, *_core.FAILURE_NAMES)


@FUZZ
@given(fields=st.dictionaries(st.sampled_from([*_core.PARAM_FIELDS, "zz", ""]), garbage_scalar, max_size=4))
def test_fuzz_params(fields: dict[str, Any]) -> None:
    try:
        p = _core.Params(**fields)
    except ERRORS as e:
        assert any(f"`{k}`" in str(e) for k in (*fields, *_core.PARAM_FIELDS)), str(e)
        return
    d = p.to_dict()
    assert all(np.isfinite(v) for v in d.values())
    assert np.isfinite(p.l) and np.isfinite(p.total_mass)


@FUZZ
@given(
    method=st.sampled_from(
        ["set_state", "apply_hip_impulse", "set_decorator_target", "set_decorator_accel", "advance"]
    ),
    arg=garbage_array,
)
def test_fuzz_simulator(method: str, arg: Any) -> None:
    s = _sim()
    before = sim_state(s)
    args: tuple[Any, ...] = {
        "set_state": ("DS", arg, Z),
        "apply_hip_impulse": (arg,),
        "set_decorator_target": (arg,),
        "set_decorator_accel": (arg,),
        "advance": (arg,),
    }[method]
    try:
        getattr(s, method)(*args)
    except ERRORS:
        assert sim_state(s) == before
        return
    # Accepted: the simulator still runs and is finite or failed with a name.
    s.advance(0.05)
    for i, status in enumerate(s.status):
        assert (status == "ok" and np.isfinite(s.q[i]).all()) or status in _core.FAILURE_NAMES.values()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    tokens=st.lists(
        st.sampled_from([*"t,0123456789.-e\n", "nan", "inf", " ", GOOD_HEADER + "\n"]), max_size=40
    )
)
def test_fuzz_csv(tmp_path: Path, tokens: list[str]) -> None:
    path = tmp_path / "fuzz.csv"
    path.write_text("".join(tokens))
    try:
        m = identify.load_measurements(str(path))
    except ValueError as e:
        assert str(path) in str(e)
        return
    assert len(m.t) >= 1 and np.all(np.diff(m.t) > 0) and np.all(m.t >= 0)
    assert all(np.isfinite(v[~np.isnan(v)]).all() for v in m.columns.values())
