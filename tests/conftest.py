import numpy as np
import pytest

import dqmr


@pytest.fixture
def tilted():
    return dqmr.Vehicle.preset("neo11-tilted")


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


def random_state(rng):
    """A random state with |roll|, |pitch| < 80°, any yaw, position within 3 m."""
    roll, pitch, yaw = rng.uniform(-1.4, 1.4, 3)
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll / 2),
        np.sin(roll / 2),
        np.cos(pitch / 2),
        np.sin(pitch / 2),
        np.cos(yaw / 2),
        np.sin(yaw / 2),
    )
    q = np.array(
        [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
    )
    return dqmr.state_from_pose(rng.uniform(-3, 3, 3), q, rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3))
