"""A controller of your own: geometric tracking on SE(3), in numpy, beside the built-in ones.

The controller is Lee, Leok & McClamroch's (2010) geometric tracking law, adapted to a fully
actuated vehicle. The tilted hexarotor pushes in any body direction, so instead of pointing its
thrust axis along the desired force (and giving the attitude away to do so) it asks for the whole
force vector in the body frame and tracks the path's own attitude at the same time:

    f_w = m (a_d + g e3) − k_x e_x − k_v e_v          world frame, e_x = p − p_d, e_v = v − v_d
    f_b = Rᵀ f_w                                      the same force in the body frame
    τ   = −k_R e_R − k_Ω e_Ω + Ω × J Ω                body frame
    e_R = ½ vee(R_dᵀ R − Rᵀ R_d),   e_Ω = Ω − Rᵀ R_d Ω_d

and returns ``{"wrench": [f_b, τ]}``, which dqmr allocates to the rotors within their limits.
The reference is the scenario's path on its schedule σ(t) (``scenario.time_law``):
p_d = α(σ), v_d = α'(σ) σ', a_d = α''(σ) σ'² + α'(σ) σ'', R_d = R(σ), and
Ω_d = σ' vee(R_dᵀ dR_d/ds), dR_d/ds by a central difference of the path's attitude quaternion in
s (step 1e-5; its error, O(h²) and rounding/h, is ~1e-11 rad/s; it matches Ω_d from the path's
analytic ``output_derivatives`` to 1e-10). The angular-acceleration feedforward of Lee's law,
−J(Ω̂ RᵀR_d Ω_d − RᵀR_d Ω̇_d), is left out: on the paper's path (5° of roll and pitch, |Ω_d| below
0.1 rad/s) it is at most 4e-3 N m, and with it λ after release moves by 2 mm (0.401 → 0.400 m).

Gains: those of dqmr's built-in PD, k_p = k_d = 4 per unit of mass or inertia, so that each
error of the linearized loop obeys ë + 4 ė + 4 e = 0, a double pole at −2/s: the same 0.5 s
error time constant as "tracking" (whose outputs are linearized to ÿ = μ with the same gains).
Hence k_x = 4 m, k_v = 4 m (N/m, N s/m) and K_R = 4 J, K_Ω = 4 J (J diagonal; for small errors
e_R is the rotation vector, so J ë_R ≈ −K_R e_R − K_Ω ė_R per axis).

The scenario is the paper's experiment (the outward spiral, the 7 s forced stop from t = 9 s),
flown in full (60 s) by PD tracking, maneuver regulation, the time-optimal recovery and this
controller, through ``scenario.run``.

    python examples/se3_controller.py [OUT]      # OUT: a folder (default: a new temporary one)

Output: the metrics table, ``lambda_max_after_release_m se3-geometric = <value>`` to the last
bit (17 digits), the wall time per control step of every flight (``us_per_step <controller> =
<value>``, the flight's wall time over its steps, dqmr's plant included: the built-ins take a few
µs, this numpy law about 100 µs more), and the Fig. 3 files written (PNG and PDF).
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

import dqmr
from dqmr import plots, report

BUILTINS = ["tracking", "regulation", "recovery-optimal"]
K_P, K_D = 4.0, 4.0  # 1/s², 1/s per unit mass (inertia): the built-ins' [gains]
H = 1e-5  # the step in s of the attitude's central difference


def rotation(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion [w, x, y, z] (body to world)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def vee(m: np.ndarray) -> np.ndarray:
    """The vector of a skew-symmetric matrix: vee(a^) = a."""
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


def position(x: np.ndarray) -> np.ndarray:
    """p = 2 q_d ⊗ q_r* (vector part), world frame, from x = [q_r, q_d, ω, v]."""
    w, v, dw, dv = x[0], x[1:4], x[4], x[5:8]
    return 2 * (-dw * v + w * dv - np.cross(dv, v))


def body_rate(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """ω = 2 vec(q* ⊗ q̇), the body rate of a quaternion moving at q̇."""
    w, v, dw, dv = q[0], q[1:], dq[0], dq[1:]
    return 2 * (w * dv - dw * v - np.cross(v, dv))


class SE3:
    """Geometric tracking on SE(3) for a fully actuated multirotor; ``command(t, x)`` once per
    control step returns the body wrench ``{"wrench": [f; τ]}``."""

    name = "se3-geometric"

    def __init__(self, scenario: dqmr.Scenario):
        self.path, self.time_law = scenario.path, scenario.time_law
        v = scenario.vehicle
        self.m, self.J = v.mass, np.asarray(v.inertia)
        self.mg = v.mass * scenario.gravity * np.array([0.0, 0.0, 1.0])
        self.k_x, self.k_v = K_P * self.m, K_D * self.m
        self.K_R, self.K_W = K_P * self.J, K_D * self.J

    def reference(self, t: float):
        """p_d, v_d, a_d (world), R_d and Ω_d (body) at time t, on the schedule σ(t)."""
        s, s1, s2 = self.time_law.at(t)
        alpha = self.path.position_derivatives(s)  # α, α', α'', α''' at σ
        p_d, v_d, a_d = alpha[0], alpha[1] * s1, alpha[2] * s1 * s1 + alpha[1] * s2
        q_minus, q_d, q_plus = self.path.attitude(np.array([s - H, s, s + H]))
        dq = (q_plus - q_minus) / (2 * H)  # dq/ds (the path keeps q0 >= 0: no sign flip here)
        return p_d, v_d, a_d, rotation(q_d), body_rate(q_d, dq) * s1

    def command(self, t: float, x: np.ndarray) -> dict:
        p_d, v_d, a_d, R_d, W_d = self.reference(t)
        R, W = rotation(x[:4]), x[8:11]
        p, v = position(x), R @ x[11:14]  # the state's velocity is in the body frame
        f_w = self.m * a_d + self.mg - self.k_x * (p - p_d) - self.k_v * (v - v_d)
        RtRd = R.T @ R_d
        e_R = 0.5 * vee(RtRd.T - RtRd)  # ½ vee(R_dᵀR − RᵀR_d)
        e_W = W - RtRd @ W_d
        tau = -self.K_R @ e_R - self.K_W @ e_W + np.cross(W, self.J @ W)
        return {"wrench": np.concatenate([R.T @ f_w, tau])}


def main(out: Path) -> dict:
    plots.headless()  # files only: no window
    scenario = dqmr.Scenario.paper()
    release = scenario.hold_windows[-1][1]
    print(f"{scenario.name}: {scenario.duration:.0f} s, holds {scenario.hold_windows}, release at {release:g} s")

    se3 = SE3(scenario)
    wall: dict[str, float] = {}  # seconds per flight, from run's progress callback

    def progress(name: str, i: int, n: int, seconds: float | None) -> None:
        if seconds is not None:
            wall[name] = seconds

    flights = scenario.run([*BUILTINS, se3], progress=progress)
    print(report.table(flights))

    f = flights[se3.name]
    print(f"lambda_max_after_release_m {se3.name} = {f['metrics']['lambda_max_after_release_m']:.17g}")
    for name, flight in flights.items():
        steps, seconds = len(flight["t"]), wall[name]
        print(f"us_per_step {name} = {1e6 * seconds / steps:.1f}  ({steps} steps in {seconds:.2f} s)")
    for p in plots.save(plots.fig3_metrics(flights, scenario), out, "fig3_metrics"):
        print(f"wrote {p}")
    return flights


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="dqmr-se3-")))
