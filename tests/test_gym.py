"""The Gymnasium environments: Gymnasium's own checker, the documented observation and reward
against the quantities they are made of, seeding and determinism, termination and truncation,
and the vector environment against single ones stepped alike."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium (the gym extra) is not installed")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import dqmr  # noqa: E402
from dqmr.gym import OBSERVED, PathFollowEnv, PathFollowVectorEnv  # noqa: E402

SPEC = {
    "vehicle": {"preset": "neo11-tilted"},
    "duration": 3.0,
    "timing": {"t0": 0.5},
    "path": {"shape": "circle", "radius": 1.0, "zeta": 0.5, "duration": 10.0},
    "disturbances": [{"kind": "hold", "start": 1.0, "duration": 0.5}],
    "sensor_noise": {"position": 0.002},
}
#: The Crazyflie with rotors that answer at once and no rotor drag, on the same path.
QUADROTOR = {
    **{k: v for k, v in SPEC.items() if k not in ("disturbances", "sensor_noise")},
    "vehicle": {"preset": "crazyflie", "tau_up": 0.0, "tau_down": 0.0, "drag": 0.0},
    "controllers": ["se3"],
    "observer": {"controllers": []},
}


@pytest.mark.parametrize(
    "spec, action",
    [
        (SPEC, "wrench"),
        (SPEC, "thrust_rates"),
        (SPEC, "speeds"),
        (SPEC, "mu"),
        (QUADROTOR, "thrust_rates"),
        (QUADROTOR, "speeds"),
    ],
)
def test_gymnasiums_checker_passes(spec, action):
    check_env(PathFollowEnv(dqmr.Scenario(spec), action=action), skip_render_check=True)


def test_a_quadrotor_takes_collective_thrust_and_body_rates_as_documented():
    # Rotors that answer at once: a₀ = 0.5 is 1.5 m g along body z (the Crazyflie makes 1.95 m g
    # at most), level, so v_z = g t / 2 exactly;
    # a roll-rate action a₁ = 0.1 asks for 0.1 π rad/s through the rate loop ω̇ = K (ω_d − ω),
    # held over each control step: ω_k = ω_d (1 − (1 − K dt)^k) (about one principal axis
    # ω × J ω = 0), with K = [rate_loop] gains[0] = 16/s.
    s = dqmr.Scenario(QUADROTOR)
    env = PathFollowEnv(s, action="thrust_rates")
    assert env.action_space.shape == (4,) and env.observation_space.shape == (OBSERVED + 4,)
    env.reset(seed=0)
    for k in range(1, 51):
        obs, *_ = env.step(np.array([0.5, 0, 0, 0], np.float32))
        assert obs[5] == pytest.approx(s.gravity * k * s.control_dt / 2, rel=1e-9)
    env.reset(seed=0)
    wanted, dt, k_x = float(np.float32(0.1)) * np.pi, s.control_dt, s.resolved["rate_loop"]["gains"][0]
    for k in range(1, 51):
        obs, *_ = env.step(np.array([0, 0.1, 0, 0], np.float32))
        assert obs[9] == pytest.approx(wanted * (1 - (1 - k_x * dt) ** k), rel=1e-9)
        assert abs(obs[10]) < 1e-12 and abs(obs[11]) < 1e-12


@pytest.mark.parametrize("action", ["wrench", "mu"])
def test_a_quadrotor_is_refused_an_action_its_rotors_cannot_give(action):
    with pytest.raises(
        dqmr.ScenarioError,
        match=rf"action = '{action}': vehicle 'crazyflie' is not fully actuated .*expected one of thrust_rates, speeds",
    ):
        PathFollowEnv(dqmr.Scenario(QUADROTOR), action=action)


def test_the_registered_ids_make_the_environments():
    env = gymnasium.make("dqmr/PathFollow-v0", scenario=dqmr.Scenario(SPEC))
    assert isinstance(env.unwrapped, PathFollowEnv)
    venv = gymnasium.make_vec(
        "dqmr/PathFollow-v0", num_envs=3, vectorization_mode="vector_entry_point", scenario=dqmr.Scenario(SPEC)
    )
    assert isinstance(venv.unwrapped, PathFollowVectorEnv) and venv.num_envs == 3


def test_observation_and_reward_are_what_the_docs_say():
    s = dqmr.Scenario(SPEC)
    env = PathFollowEnv(s, action="wrench")
    obs, info = env.reset(seed=3)
    assert obs.shape == (OBSERVED + 6,) and env.observation_space.contains(obs)
    # At rest at the path's start: no error but the sensor noise, hover-free rotors at their speeds.
    assert np.abs(obs[:3]).max() < 0.01 and obs[12] == info["lambda"] == 0.0
    np.testing.assert_allclose(obs[OBSERVED:], s.vehicle.hover_speeds() / s.vehicle.speed_limits[1], rtol=1e-12)
    total = 0.0
    for _ in range(100):
        obs, reward, terminated, truncated, info = env.step(np.zeros(6, np.float32))  # the hover wrench
        effort = np.mean(obs[OBSERVED:] ** 2)
        assert reward == pytest.approx(-(obs[12] + 0.1 * abs(obs[13]) + 0.01 * effort), rel=1e-12)
        total += reward
    assert not (terminated or truncated) and info["time"] == pytest.approx(100 * s.control_dt)
    # The schedule starts at t0 = 0.5 s: 0.2 s of hover in, the desired point has not moved.
    assert obs[14] == 0.0 and obs[12] < 1e-6
    # An action of 1 on the force's z axis is hover + m g / 2: the vehicle climbs at g / 2 once
    # the motors (first-order, τ = 18.2 ms, on speed: on thrust to first order) have caught up.
    env.reset(seed=3)
    for _ in range(50):
        obs, *_ = env.step(np.array([0, 0, 1, 0, 0, 0], np.float32))
    t, tau = 50 * s.control_dt, s.vehicle.motor_time_constants[0][0]
    assert obs[5] == pytest.approx(0.5 * s.gravity * (t - tau * (1 - np.exp(-t / tau))), rel=0.02)


def test_the_same_seed_flies_the_same_episode_and_another_seed_other_noise():
    env = PathFollowEnv(dqmr.Scenario(SPEC))
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, (200, 6)).astype(np.float32)

    def episode(seed):
        obs = [env.reset(seed=seed)[0]]
        obs += [env.step(a)[0] for a in actions]
        return np.array(obs)

    a, b, c = episode(5), episode(5), episode(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:, :3], c[:, :3])  # the position noise differs
    np.testing.assert_array_equal(a[:, OBSERVED:], c[:, OBSERVED:])  # the rotors, not the sensors


def test_a_crash_terminates_and_the_duration_truncates():
    s = dqmr.Scenario(SPEC)
    env = PathFollowEnv(s, action="speeds")
    env.reset(seed=0)
    for _ in range(2000):
        obs, reward, terminated, truncated, info = env.step(np.ones(6, np.float32))  # full throttle
        if terminated or truncated:
            break
    assert terminated and not truncated and "crashed" in info["reason"]
    # The crash costs a step's worth for each step left.
    left = env.episode_steps - round(info["time"] / s.control_dt)
    effort = np.mean(obs[OBSERVED:] ** 2)
    assert left > 0 and reward == pytest.approx(-(obs[12] + 0.1 * abs(obs[13]) + 0.01 * effort) - left, rel=1e-12)
    env = PathFollowEnv(s, action="wrench")
    env.reset(seed=0)
    steps = round(s.duration / s.control_dt)
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(np.zeros(6, np.float32))
        assert truncated == (k == steps - 1) and not terminated


def test_the_vector_environment_is_single_environments_stepped_alike():
    s = dqmr.Scenario(SPEC)
    venv = PathFollowVectorEnv(4, s, action="wrench", threads=2)
    obs, _ = venv.reset(seed=11)
    seeds = np.random.default_rng(11).integers(2**63, size=4)
    singles = [
        dqmr._core.Episodes(dqmr._core.Scenario.from_dict({**s.spec, "controllers": ["tracking"]}), [int(x)], "wrench", 1)
        for x in seeds
    ]
    actions = np.random.default_rng(1).uniform(-0.3, 0.3, (50, 4, 6)).astype(np.float32)
    for a in actions:
        obs, reward, terminated, truncated, info = venv.step(a)
        for i, e in enumerate(singles):
            single = e.step(venv._setup.physical(a[i], (6,)))[0][0]
            np.testing.assert_array_equal(obs[i], single)
    assert venv.observation_space.shape == (4, OBSERVED + 6) and venv.action_space.shape == (4, 6)


def test_the_vector_environment_resets_a_finished_vehicle_on_the_next_step():
    s = dqmr.Scenario({**SPEC, "duration": 0.02, "disturbances": []})  # 10 control steps
    venv = PathFollowVectorEnv(2, s, threads=1)
    venv.reset(seed=0)
    zeros = np.zeros((2, 6), np.float32)
    for _ in range(9):
        _, _, terminated, truncated, _ = venv.step(zeros)
        assert not (terminated.any() or truncated.any())
    _, _, terminated, truncated, _ = venv.step(zeros)
    assert truncated.all() and not terminated.any()
    obs, reward, terminated, truncated, _ = venv.step(zeros)
    assert (reward == 0).all() and not (terminated.any() or truncated.any())
    assert np.abs(obs[:, 3:6]).max() == 0.0  # at rest again, where the episode starts


def test_randomized_resets_move_the_holds_and_add_wind_as_documented():
    s = dqmr.Scenario({**SPEC, "duration": 8.0})
    env = PathFollowEnv(s, randomize=True)
    ((start, end),) = s.hold_windows
    seen = set()
    for seed in range(20):
        env.reset(seed=seed)
        core = env._setup.core(np.random.default_rng(seed))
        ((a, b),) = core.hold_windows
        assert s.t0 <= a <= s.t0 + 0.5 * (s.time_law.end_time - s.t0) + 1e-12
        assert 0.5 * (end - start) <= b - a <= 1.5 * (end - start)
        seen.add(round(a, 6))
    assert len(seen) == 20  # every seed its own hold


def test_a_randomized_vector_environment_gives_each_vehicle_its_own_scenario():
    s = dqmr.Scenario({**SPEC, "duration": 8.0})
    venv = PathFollowVectorEnv(6, s, randomize=True, threads=2)
    venv.reset(seed=4)
    zeros = np.zeros((6, 6), np.float32)
    for _ in range(round(3.0 / s.control_dt)):
        obs, *_ = venv.step(zeros)
    # Hovering under six winds of their own, the vehicles drift six ways.
    assert len({round(float(x), 6) for x in obs[:, 0]}) == 6
    again = PathFollowVectorEnv(6, s, randomize=True, threads=1)
    again.reset(seed=4)
    for _ in range(round(3.0 / s.control_dt)):
        same, *_ = again.step(zeros)
    np.testing.assert_array_equal(same, obs)  # the seed fixes every vehicle's draw
    other = dqmr._core.Scenario.from_dict({**s.spec, "controllers": ["tracking"], "rates": {"control_hz": 250.0}})
    with pytest.raises(ValueError, match="expected the batch's vehicle"):
        venv._episodes.reset(0, 1, other)


@pytest.mark.parametrize(
    ("kwargs", "says"),
    [
        ({"reward_weights": (float("nan"), 0.1, 0.01)}, r"reward_weights = .*: expected three finite numbers"),
        ({"reward_weights": (1.0, 0.1)}, r"reward_weights = .*: expected three finite numbers"),
        ({"reward_weights": ("a", 0.1, 0.01)}, r"reward_weights = .*: expected numbers"),
        ({"crash_penalty": float("inf")}, r"crash_penalty = inf: expected a finite number"),
        ({"crash_penalty": [1.0, 2.0]}, r"crash_penalty = \[1.0, 2.0\]: expected a finite number"),
    ],
)
def test_a_reward_that_would_not_be_a_finite_number_is_refused(kwargs, says):
    for make in (PathFollowEnv, lambda **k: PathFollowVectorEnv(num_envs=2, **k)):
        with pytest.raises(dqmr.ScenarioError, match=says):
            make(**kwargs)


@pytest.mark.parametrize("num_envs", [0, -3, 2.5, True, "4"])
def test_a_vector_environment_of_no_vehicles_is_refused(num_envs):
    with pytest.raises(dqmr.ScenarioError, match=rf"num_envs = {num_envs!r}: expected a whole number of at least 1"):
        PathFollowVectorEnv(num_envs=num_envs)


@pytest.mark.parametrize("action", ["wrench", "thrust_rates", "speeds", "mu"])
def test_a_nan_action_ends_the_episode_naming_the_entry(action):
    env = PathFollowEnv(dqmr.Scenario(SPEC), action=action)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    a[1] = np.nan
    obs, reward, terminated, truncated, info = env.step(a)
    assert terminated and not truncated and np.isfinite(reward)
    assert "diverged" in info["reason"] and "NaN" in info["reason"], info["reason"]


def test_bad_actions_seeds_and_scenarios_are_refused_naming_them():
    env = PathFollowEnv(dqmr.Scenario(SPEC))
    env.reset(seed=0)
    for action, message in [
        (np.full(6, 0.1j), "action: expected real numbers, got complex ones"),
        (np.zeros(3), r"action of shape \(3,\): expected \(6,\) \(wrench"),
        ([[0.0] * 6], r"action of shape \(1, 6\): expected \(6,\)"),
        ("a", "action = 'a': expected numbers"),
    ]:
        with pytest.raises(dqmr.ScenarioError, match=message):
            env.step(action)
    venv = PathFollowVectorEnv(2, dqmr.Scenario(SPEC), threads=1)
    for seed in ("a", -1, 1.5, True):
        with pytest.raises(dqmr.ScenarioError, match=r"seed = .*: expected a whole number >= 0, or None"):
            venv.reset(seed=seed)
    venv.reset(seed=3)
    with pytest.raises(dqmr.ScenarioError, match=r"action of shape \(6,\): expected \(2, 6\)"):
        venv.step(np.zeros(6))
    with pytest.raises(dqmr.ScenarioError, match="scenario = 5: expected a dqmr.Scenario"):
        PathFollowEnv(5)
