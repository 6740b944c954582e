"""Feedback linearization checked from Python against finite differences of the model."""

import numpy as np
import pytest
from conftest import random_state

import dqmr


def ydot(vehicle, x):
    """ẏ = vec parts of the pose derivative, from the model (11)."""
    d = dqmr.state_derivative(vehicle, x, np.zeros(6))
    return np.concatenate([d[1:4], d[5:8]])


def ydd_numeric(vehicle, x, u):
    """ÿ along the model's flow: 4th-order central difference of ẏ(x) in the direction ẋ(x, u)."""
    xdot = dqmr.state_derivative(vehicle, x, u)
    h = 1e-4
    f = lambda c: ydot(vehicle, x + c * h * xdot)  # noqa: E731
    return (f(-2) - f(2) + 8 * (f(1) - f(-1))) / (12 * h)


def gravity_body(x, m, g=dqmr.GRAVITY):
    w, v = x[0], x[1:4]
    r = np.array(
        [
            [1 - 2 * (v[1] ** 2 + v[2] ** 2), 2 * (v[0] * v[1] - w * v[2]), 2 * (v[0] * v[2] + w * v[1])],
            [2 * (v[0] * v[1] + w * v[2]), 1 - 2 * (v[0] ** 2 + v[2] ** 2), 2 * (v[1] * v[2] - w * v[0])],
            [2 * (v[0] * v[2] - w * v[1]), 2 * (v[1] * v[2] + w * v[0]), 1 - 2 * (v[0] ** 2 + v[1] ** 2)],
        ]
    )
    return r.T @ np.array([0.0, 0.0, -m * g])


def test_second_derivative_is_d_plus_e_u(tilted, rng):
    for _ in range(200):
        x = random_state(rng)
        u = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-40, 40, 3)])
        E, D = dqmr.linearize(tilted, x)
        analytic = D + E @ (u + np.concatenate([np.zeros(3), gravity_body(x, tilted.mass)]))
        numeric = ydd_numeric(tilted, x, u)
        assert np.linalg.norm(analytic - numeric) <= 1e-8 * max(1.0, np.linalg.norm(numeric))


def test_linearizing_input_gives_mu_with_gravity(tilted, rng):
    for _ in range(100):
        x = random_state(rng)
        mu = rng.uniform(-5, 5, 6)
        u = dqmr.linearizing_input(tilted, x, mu)
        assert np.allclose(ydd_numeric(tilted, x, u), mu, rtol=0, atol=1e-8 * max(1.0, np.abs(mu).max()))


def test_determinant_of_e(tilted, rng):
    for _ in range(50):
        x = random_state(rng)
        E, _ = dqmr.linearize(tilted, x)
        expected = x[0] ** 2 / (64 * tilted.mass**3 * np.linalg.det(tilted.inertia))
        assert np.linalg.det(E) == pytest.approx(expected, rel=1e-9)


def test_z_coordinates_are_outputs_and_their_rates(tilted, rng):
    x = random_state(rng)
    z = dqmr.z_coordinates(x)
    assert np.allclose(z[:6], np.concatenate([x[1:4], x[5:8]]))
    assert np.allclose(z[6:], ydot(tilted, x), atol=1e-14)


def test_near_half_turn_is_refused(tilted):
    eps = 1e-4
    x = dqmr.state_from_pose([0, 0, 0], [np.sin(eps), np.cos(eps), 0, 0])
    with pytest.raises(ValueError, match="singularity"):
        dqmr.linearize(tilted, x)
    with pytest.raises(ValueError, match="q_r0"):
        dqmr.linearizing_input(tilted, x, np.zeros(6))
