"""Gymnasium environments for learning path following on dqmr's plant (the ``gym`` extra).

```pycon
>>> import gymnasium, dqmr.gym
>>> env = gymnasium.make("dqmr/PathFollow-v0", scenario="paper", action="wrench")
>>> obs, info = env.reset(seed=1)
>>> obs.shape
(22,)

```

One step is one control period of the scenario (2 ms for the paper's 500 Hz) on the native
plant, with the scenario's holds, wind, gusts, turbulence and sensor noise (filtered by its
``[estimator]``, if it has one, before the observation is made of it); an episode lasts the
scenario's ``duration`` (truncated) unless the vehicle crashes by its ``[limits]`` (terminated).

**Observation** (float64, 16 + n): position error p − p_d and velocity error v − v_d against the
schedule's reference at σ(t) (world frame, m, m/s); attitude error, the vector part of q_d* q
(scalar part made positive); body rate ω (rad/s); λ and Δ (m, the paper's (34) and (35), of the
true state); the schedule's and the foot point's progress σ/S and s/S; each rotor's speed over
its w_max.

**Action** (float32 in [-1, 1], by ``action``): ``"wrench"`` (6): body force and torque about
the hover wrench, ``hover + a · [F, F, F, T, T, T]`` with F = m g / 2 and T = 0.5 N m, allocated
within the rotor limits; ``"thrust_rates"`` (4): collective thrust along body z and body rates,
``[m g (1 + a₀), a₁..₃ · (π, π, π/2) rad/s]``, through the core's body-rate loop (the scenario's
``[rate_loop]``) and the allocation, as a quadrotor's flight controller takes them;
``"speeds"`` (n): ``w_min + (a + 1)/2 (w_max − w_min)`` per rotor; ``"mu"`` (6): the paper's
linearizing input μ = 2 a (world-frame outputs), through dqmr's linearization. A vehicle that is
not fully actuated (a quadrotor, a coplanar airframe) flies ``"thrust_rates"`` or ``"speeds"``.

**Reward**: ``−(k_λ λ + k_Δ |Δ| + k_u u)`` per step, ``u`` the mean of (w/w_max)² over the
rotors, weights ``reward_weights = (1, 0.1, 0.01)``; a crash costs ``crash_penalty`` (1) for
every step it leaves unflown, so that crashing early never pays against flying on 1 m off.

**Randomization**: every reset draws the turbulence and sensor noise from the reset's seed; with
``randomize=True`` the scenario's holds also start anywhere in the first half of the schedule and
last 0.5 to 1.5 times as long, and a constant wind of up to 1 m/s blows horizontally (in the
vector environment, each vehicle its own).
"""

from __future__ import annotations

import copy
import os

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from ._arrays import floats
from .errors import ScenarioError
from .scenario import Scenario

#: Action kinds.
ACTIONS = ("wrench", "thrust_rates", "speeds", "mu")
#: Action kinds a vehicle that is not fully actuated can fly.
UNDERACTUATED_ACTIONS = ("thrust_rates", "speeds")
#: Observed entries before the rotor speeds (see the module docstring), the core's.
OBSERVED = _core.OBSERVED
#: Torque scale of the "wrench" action, N m.
TORQUE_SCALE = 0.5
#: μ scale of the "mu" action.
MU_SCALE = 2.0
#: Body-rate scale of the "thrust_rates" action (roll, pitch, yaw), rad/s.
RATE_SCALE = np.array([np.pi, np.pi, np.pi / 2])


class _Setup:
    """A scenario as the environments fly it: the spaces, the action scaling, the reward."""

    def __init__(self, scenario, action: str, reward_weights, crash_penalty: float, randomize: bool):
        if action not in ACTIONS:
            raise ScenarioError(f"action = {action!r}: expected one of {', '.join(ACTIONS)}")
        if not isinstance(scenario, (Scenario, str, os.PathLike)):
            raise ScenarioError(
                f"scenario = {scenario!r}: expected a dqmr.Scenario, a bundled scenario's name or a scenario file"
            )
        self.scenario = scenario if isinstance(scenario, Scenario) else Scenario.load(scenario)
        v = self.scenario.vehicle
        if not v.is_fully_actuated and action not in UNDERACTUATED_ACTIONS:
            raise ScenarioError(
                f"action = {action!r}: vehicle {v.name!r} is not fully actuated (allocation rank {v.rank}), so a "
                f"{action} action would ask for what its rotors cannot do; expected one of {', '.join(UNDERACTUATED_ACTIONS)}"
            )
        # Only a cheap controller the vehicle can serve is built with it (the scenario's list may
        # hold the TOPP ones).
        cheap = "tracking" if v.is_fully_actuated else "se3"
        self.spec = {**copy.deepcopy(self.scenario.spec), "controllers": [cheap]}
        self.action, self.randomize = action, randomize
        self.fixed = _core.Scenario.from_dict(self.spec)
        self.weights, penalty = floats("reward_weights", reward_weights), floats("crash_penalty", crash_penalty)
        if self.weights.shape != (3,) or not np.all(np.isfinite(self.weights)):
            raise ScenarioError(f"reward_weights = {reward_weights!r}: expected three finite numbers (λ, Δ, rotors)")
        if penalty.shape != () or not np.isfinite(penalty):
            raise ScenarioError(f"crash_penalty = {crash_penalty!r}: expected a finite number")
        self.crash_penalty = float(penalty)
        self.n = v.n_rotors
        self.w_min, self.w_max = (np.asarray(w, dtype=float) for w in v.speed_limits)
        weight = v.mass * self.scenario.gravity
        self.hover = np.array([0.0, 0.0, weight, 0.0, 0.0, 0.0])
        self.scale = np.array([weight / 2] * 3 + [TORQUE_SCALE] * 3)
        self.thrust_rates = np.array([weight, *RATE_SCALE])
        width = {"speeds": self.n, "thrust_rates": 4}.get(action, 6)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBSERVED + self.n,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (width,), np.float32)

    def core(self, rng: np.random.Generator | None):
        """The core scenario of one episode: the file's, or randomized by ``rng``."""
        if not (self.randomize and rng is not None):
            return self.fixed
        spec = copy.deepcopy(self.spec)
        law = self.scenario.time_law
        start, end = self.scenario.t0, self.scenario.t0 + 0.5 * (law.end_time - self.scenario.t0)
        for d in spec.get("disturbances", []):
            if d["kind"] == "hold":
                d["duration"] = float(d["duration"] * rng.uniform(0.5, 1.5))
                d["start"] = float(rng.uniform(start, max(start, min(end, self.scenario.duration - d["duration"] - 1.0))))
        wind = rng.uniform(-1.0, 1.0, 2)
        spec["disturbances"] = [
            *spec.get("disturbances", []),
            {"kind": "wind", "velocity": [*map(float, wind / max(1.0, np.hypot(*wind))), 0.0]},
        ]
        return _core.Scenario.from_dict(spec)

    def physical(self, actions, shape: tuple[int, ...]) -> np.ndarray:
        """Normalized actions of ``shape`` ((width,) for one vehicle, (N, width) for N) in
        physical units, (N, width) (in place on one copy: at 1024 vehicles the temporaries of a
        plain expression were a tenth of a step); anything else is refused naming the action."""
        a = np.array(floats("action", actions))
        if a.shape != shape:
            raise ScenarioError(f"action of shape {a.shape}: expected {shape} ({self.action}, normalized to [-1, 1])")
        a = np.atleast_2d(a)
        np.clip(a, -1.0, 1.0, out=a)
        if self.action == "speeds":
            a += 1.0
            a *= (self.w_max - self.w_min) / 2.0
            a += self.w_min
        elif self.action == "wrench":
            a *= self.scale
            a += self.hover
        elif self.action == "thrust_rates":
            a[:, 0] += 1.0
            a *= self.thrust_rates
        else:
            a *= MU_SCALE
        return a

    def reward(self, obs: np.ndarray, terminated: np.ndarray, steps_left) -> np.ndarray:
        """The reward of each vehicle; ``steps_left`` (a function of no argument, giving each
        episode's steps left) is asked only when a vehicle crashed."""
        rotors = obs[:, OBSERVED:]
        k = self.weights
        r = k[0] * obs[:, 12]
        r += k[1] * np.abs(obs[:, 13])
        r += (k[2] / self.n) * np.einsum("ij,ij->i", rotors, rotors)
        np.negative(r, out=r)
        if terminated.any():
            r -= self.crash_penalty * steps_left() * terminated
        return r


def _steps_left(episodes) -> np.ndarray:
    """Control steps each episode has left to its end."""
    return episodes.lengths - episodes.steps


def _info(obs: np.ndarray, i: int, reason: str | None, t: float) -> dict:
    return {"lambda": float(obs[i, 12]), "delta": float(obs[i, 13]), "time": float(t), "reason": reason}


class PathFollowEnv(gymnasium.Env):
    """One vehicle following a scenario's path (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario="paper",
        action: str = "wrench",
        reward_weights=(1.0, 0.1, 0.01),
        crash_penalty: float = 1.0,
        randomize: bool = False,
    ):
        self._setup = _Setup(scenario, action, reward_weights, crash_penalty, randomize)
        self.observation_space, self.action_space = self._setup.observation_space, self._setup.action_space
        self._episodes = _core.Episodes(self._setup.core(None), [0], action, 1)

    @property
    def scenario(self) -> Scenario:
        return self._setup.scenario

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        core = self._setup.core(self.np_random)
        self._episodes = _core.Episodes(core, [int(self.np_random.integers(2**63))], self._setup.action, 1)
        obs = self._episodes.observe()
        return obs[0], _info(obs, 0, None, 0.0)

    def step(self, action):
        obs, terminated, truncated, reasons = self._episodes.step(self._setup.physical(action, self.action_space.shape))
        reward = self._setup.reward(obs, terminated, lambda: _steps_left(self._episodes))
        return (
            obs[0],
            float(reward[0]),
            bool(terminated[0]),
            bool(truncated[0]),
            _info(obs, 0, reasons[0], self._episodes.time[0]),
        )

    @property
    def episode_steps(self) -> int:
        """Control steps of a whole episode (the scenario's duration)."""
        return int(self._episodes.lengths[0])


class PathFollowVectorEnv(VectorEnv):
    """``num_envs`` vehicles stepped in one call into the core (GIL released, ``threads``
    threads), reset one by one when done (Gymnasium's next-step autoreset)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 64,
        scenario="paper",
        action: str = "wrench",
        reward_weights=(1.0, 0.1, 0.01),
        crash_penalty: float = 1.0,
        randomize: bool = False,
        threads: int | None = None,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ScenarioError(f"num_envs = {num_envs!r}: expected a whole number of at least 1")
        self._setup = _Setup(scenario, action, reward_weights, crash_penalty, randomize)
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space = self._setup.observation_space, self._setup.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._threads = threads or os.cpu_count() or 1
        self._core = self._setup.core(None)
        self._episodes = _core.Episodes(self._core, list(range(self.num_envs)), action, self._threads)
        self._done = np.zeros(self.num_envs, dtype=bool)
        self._rng = np.random.default_rng()

    @property
    def scenario(self) -> Scenario:
        return self._setup.scenario

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ScenarioError(f"seed = {seed!r}: expected a whole number >= 0, or None")
        self._rng = np.random.default_rng(seed)
        seeds = [int(s) for s in self._rng.integers(2**63, size=self.num_envs)]
        self._episodes = _core.Episodes(self._core, seeds, self._setup.action, self._threads)
        if self._setup.randomize:
            for i, s in enumerate(seeds):
                self._episodes.reset(i, s, self._setup.core(self._rng))
        self._done[:] = False
        return self._episodes.observe(), {}

    def _restart(self, i: int) -> None:
        seed = int(self._rng.integers(2**63))
        if self._setup.randomize:
            self._episodes.reset(i, seed, self._setup.core(self._rng))
        else:
            self._episodes.reset(i, seed)

    def step(self, actions):
        # A vehicle done last step is not stepped (its episode is over): it starts again and
        # reports its first observation, reward 0, neither terminated nor truncated.
        was_done = self._done.copy()
        obs, terminated, truncated, reasons = self._episodes.step(self._setup.physical(actions, self.action_space.shape))
        reward = self._setup.reward(obs, terminated, lambda: _steps_left(self._episodes))
        if was_done.any():
            for i in np.flatnonzero(was_done):
                self._restart(int(i))
            obs[was_done] = self._episodes.observe()[was_done]
            reward[was_done], terminated[was_done], truncated[was_done] = 0.0, False, False
            reasons = [None if d else r for d, r in zip(was_done, reasons)]
        self._done = terminated | truncated
        info = {"reason": reasons, "lambda": obs[:, 12].copy(), "delta": obs[:, 13].copy()}
        return obs, reward, terminated, truncated, info

    @property
    def episode_steps(self) -> np.ndarray:
        """Control steps of each vehicle's whole episode (the scenario's duration)."""
        return self._episodes.lengths.astype(int)


gymnasium.register(id="dqmr/PathFollow-v0", entry_point=PathFollowEnv, vector_entry_point=PathFollowVectorEnv)
