"""The closed loop against an independent simulation in plain numpy, without rrc_drake or Drake code.

docs/frames-and-signs.md's closed-form H and V_cc, P = k·max(0, −z), docs/adaptation-law.md's laws at 1 ms,
RK4 at 50 µs.
"""

from pathlib import Path

import numpy as np
import pytest

from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.simulation.simulate import simulate_closed_loop

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
N, K_WALL, DAMPING, H_CTRL = 4, 1e4, 40.0, 1e-3
S = np.tril(np.ones((N, N)))
_mass, _c = 10.0 * np.ones(N), 0.5 * np.ones(N)
M_AB = np.zeros((N, N))
for a in range(N):
    for b in range(N):
        lo, hi = min(a, b), max(a, b)
        M_AB[a, b] = (
            _mass[a] / 12 + _mass[a] * _c[a] ** 2 + _mass[a + 1 :].sum()
            if a == b
            else (_mass[hi] * _c[hi] + _mass[hi + 1 :].sum())
        )


def dynamics(q, v):
    phi, phidot = S @ q, S @ v
    d = phi[:, None] - phi[None, :]
    return S.T @ (M_AB * np.cos(d)) @ S, S.T @ ((M_AB * np.sin(d)) @ phidot**2)


def kinematics(q):
    phi = S @ q
    return np.cos(phi).sum(), np.sin(phi).sum(), -S.T @ np.sin(phi), S.T @ np.cos(phi)


def acceleration(q, v, T):
    H, V = dynamics(q, v)
    _, z, _, Jz = kinematics(q)
    return np.linalg.solve(H, T + Jz * K_WALL * max(0.0, -z) - V - DAMPING * v)


class Law:
    """K = K(0) + k1 Σ h r s + k2 r s for a stack of scalar gains (docs/adaptation-law.md)."""

    def __init__(self, G0, k1, k2):
        self.G0, self.k1, self.k2 = (np.array(x, float) for x in (G0, k1, k2))
        self.I = np.zeros_like(self.G0)

    def step(self, r, sigma):
        R = r * sigma
        G = self.G0 + self.k1 * self.I + self.k2 * R
        self.I = self.I + H_CTRL * R
        return G @ sigma


def simulate(theta0, x0, A0, w, duration, wp):
    pos = Law([0, 444, 1130, 0, 0, 0], [2.30e5, 2.17e6, 6.85e4, 9.88e3, 3.60e6, 3.83e4], [241, 0, 0, 0, 0, 0])
    frc = Law([0, 29.6, 3.20, 585], [19.2, 3.53, 0.331, 0], [0, 0, 0, 0])
    X = 0.0
    q, v = np.array(theta0, float), np.zeros(N)
    qs, Ts = [], []
    for k in range(round(duration / H_CTRL) + 1):
        t = k * H_CTRL
        x, z, Jx, Jz = kinematics(q)
        J = np.vstack([Jx, -Jz])  # constraint frame: y_C = [x; −z]
        xd, xdd, xddd = x0 + A0 - A0 * np.cos(w * t), A0 * w * np.sin(w * t), A0 * w * w * np.cos(w * t)
        E, Ed = xd - x, xdd - Jx @ v
        Fp = pos.step(E + 0.0882 * Ed, np.array([1, E, Ed, xd, xdd, xddd]))
        Ef, zdot = 10.0 - K_WALL * max(0.0, -z), -Jz @ v
        Ff = frc.step(Ef + 11.6 * X, np.array([1, X, Ef, -zdot])) + 10.0
        X += H_CTRL * Ef
        T = J.T @ np.array([Fp, Ff])
        if wp:
            H, V = dynamics(q, v)
            Hi = np.linalg.inv(H)
            T = T + (np.eye(N) - J.T @ np.linalg.inv(J @ Hi @ J.T) @ J @ Hi) @ (V + DAMPING * v)
        qs.append(q.copy())
        Ts.append(T)
        dt = H_CTRL / 20  # RK4, torque held over the period
        for _ in range(20):
            a1 = acceleration(q, v, T)
            q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
            a2 = acceleration(q2, v2, T)
            q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
            a3 = acceleration(q3, v3, T)
            q4, v4 = q + dt * v3, v + dt * a3
            a4 = acceleration(q4, v4, T)
            q, v = q + dt / 6 * (v + 2 * v2 + 2 * v3 + v4), v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return np.array(qs), np.array(Ts)


@pytest.mark.parametrize("controller", ["proposed", "wp"])
def test_closed_loop_matches_an_independent_simulation(controller):
    scenario = LoadScenario(filename=EXAMPLES / "sim1b.yaml")
    scenario.duration = 0.3
    scenario.simulator.accuracy = 1e-9
    run = simulate_closed_loop(MakeClosedLoop(scenario, controller), scenario)
    qs, Ts = simulate(run.theta0, 2.0, 0.8, 1.25, scenario.duration, wp=controller == "wp")
    k = len(qs) - 1  # the last logged torque row repeats (the run ends on a sample)
    dtheta, dT = np.abs(run.signals["theta"] - qs).max(), np.abs(run.signals["T"][:k] - Ts[:k]).max()
    print(f"{controller}: max |Δθ| = {dtheta:.2e} rad, max |ΔT| = {dT:.2e} N·m")
    assert dtheta < 1e-8
    assert dT < 1e-5
