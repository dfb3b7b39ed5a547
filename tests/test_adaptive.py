"""Tests of Seraji's adaptive laws (4), (5), (6), (19) in rrc_drake.systems.adaptive.

Each law is checked against a formula recomputed here by hand (plain numpy, element by element), driven
through a Drake Context, and in closed loop with 1-DOF plants the controller knows nothing about.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from rrc_drake.systems.adaptive import (
    AdaptiveCartesianController,
    AdaptiveConstraintController,
    AdaptiveForceController,
    AdaptiveGain,
    AdaptivePositionController,
    ConstraintLawParams,
    ForceLawParams,
    PositionLawParams,
)
from rrc_drake.systems.trajectory import DesiredTrajectory, DesiredTrajectoryParams

H = 1e-3  # controller period [s]

POSITION_INPUTS = ("x_d", "xdot_d", "xddot_d", "x", "xdot")
CONSTRAINT_INPUTS = ("psi_d", "psidot_d", "psiddot_d", "psi", "psidot")
FORCE_INPUTS = ("P_d", "P", "zdot")
TRACKING_GAINS = ("d_p", "K_pp", "K_vp", "C", "B", "A")
FORCE_GAINS = ("d_f", "K_I", "K_pf", "K_vf")


# ----------------------------------------------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------------------------------------------


def _step(
    system: LeafSystem, context: Context, inputs: dict[str, np.ndarray], k: int
) -> dict[str, np.ndarray]:
    """Fixes the inputs, runs the system's periodic discrete update at t_k = k h, returns the named state."""
    context.SetTime(k * H)
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float))
    new = system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()
    context.SetDiscreteState(new)
    return system.unpack_adaptive_state(new)


def _frozen(gain: AdaptiveGain) -> AdaptiveGain:
    return dataclasses.replace(gain, k1=0.0, k2=0.0)


def _initial(gain: AdaptiveGain, size: int, width: int) -> np.ndarray:
    """K(0) recomputed independently of AdaptiveGain.initial_matrix."""
    K = np.zeros((size, width))
    if gain.initial_values:
        v = list(gain.initial_values)
        if width == 1:
            for a in range(size):
                K[a, 0] = v[a]
        elif len(v) == size:
            for a in range(size):
                K[a, a] = v[a]
        else:
            for a in range(size):
                for b in range(size):
                    K[a, b] = v[a * size + b]
    else:
        for a in range(size):
            if width == 1:
                K[a, 0] = gain.initial
            else:
                K[a, a] = gain.initial
    return K


class _ReferenceLaw:
    """Seraji's law recomputed element by element: K_k = K0 + k1 I_k + k2 r sᵀ, I_{k+1} = I_k + h r sᵀ."""

    def __init__(self, params: object, names: tuple[str, ...], size: int):
        self.size = size
        self.gains = {n: getattr(params, n) for n in names}
        self.K0 = {n: _initial(g, size, 1 if n.startswith("d_") else size) for n, g in self.gains.items()}
        self.I = {n: np.zeros_like(K) for n, K in self.K0.items()}
        self.decay = 1.0 - H * getattr(params, "leakage", 0.0)  # σ-modification: I ← (1 − hσ) I + h r sᵀ

    def step(self, r: np.ndarray, s: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        u = np.zeros(self.size)
        K_used = {}
        for name, gain in self.gains.items():
            K0, I, reg = self.K0[name], self.I[name], s[name]
            K = np.zeros_like(K0)
            for a in range(K.shape[0]):
                for b in range(K.shape[1]):
                    K[a, b] = K0[a, b] + gain.k1 * I[a, b] + gain.k2 * r[a] * reg[b]
                    u[a] += K[a, b] * reg[b]
            for a in range(K.shape[0]):
                for b in range(K.shape[1]):
                    I[a, b] = self.decay * I[a, b] + H * r[a] * reg[b]
            K_used[name] = K
        return u, K_used


def _reference_tracking(params: PositionLawParams, size: int, sequence: list[dict[str, np.ndarray]], names):
    """Hand-computed outputs and gains of (4)/(19) for a scripted input sequence."""
    law = _ReferenceLaw(params, TRACKING_GAINS, size)
    yd, ydd, yddd, y, yd_ = names
    out = []
    for inp in sequence:
        E = inp[yd] - inp[y]
        Edot = inp[ydd] - inp[yd_]
        r = params.W_p * E + params.W_v * Edot
        s = {"d_p": [1.0], "K_pp": E, "K_vp": Edot, "C": inp[yd], "B": inp[ydd], "A": inp[yddd]}
        u, K = law.step(r, s)
        out.append((u, K, {n: I.copy() for n, I in law.I.items()}))
    return out


def _reference_force(params: ForceLawParams, size: int, sequence: list[dict[str, np.ndarray]]):
    """Hand-computed outputs, gains and ∫E_f of (5) for a scripted input sequence."""
    law = _ReferenceLaw(params, FORCE_GAINS, size)
    X = np.zeros(size)
    out = []
    for inp in sequence:
        E = inp["P_d"] - inp["P"]
        r = params.W_pf * E + params.W_If * X
        s = {"d_f": [1.0], "K_I": X.copy(), "K_pf": E, "K_vf": -inp["zdot"]}
        u, K = law.step(r, s)
        X = X + H * E
        out.append((u + inp["P_d"], K, {n: I.copy() for n, I in law.I.items()}, X.copy()))
    return out


def _random_sequence(rng: np.random.Generator, names: tuple[str, ...], size: int, n: int):
    return [{name: rng.normal(scale=0.5, size=size) for name in names} for _ in range(n)]


class _Mass1Dof(LeafSystem):
    """m q̈ = F − c q̇ − P with P = k·max(0, q): a mass–damper (k = 0) or a mass pressing on a spring wall.

    Continuous state [q, q̇], at rest at q0 by default. Outputs "x" (= q), "xdot" (= q̇), "P". The
    controller knows none of m, c, k.
    """

    def __init__(self, m: float, c: float, k: float = 0.0, q0: float = 0.0):
        super().__init__()
        self.m, self.c, self.k = m, c, k
        self._F = self.DeclareVectorInputPort(name="F", size=1)
        self.DeclareContinuousState(BasicVector([q0, 0.0]), 1, 1, 0)
        xc = {self.xc_ticket()}
        self.DeclareVectorOutputPort("x", 1, self._CalcQ, prerequisites_of_calc=xc)
        self.DeclareVectorOutputPort("xdot", 1, self._CalcQdot, prerequisites_of_calc=xc)
        self.DeclareVectorOutputPort("P", 1, self._CalcP, prerequisites_of_calc=xc)

    def _contact(self, q: float) -> float:
        return self.k * max(0.0, q)

    def _CalcQ(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_continuous_state_vector()[0])

    def _CalcQdot(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_continuous_state_vector()[1])

    def _CalcP(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self._contact(context.get_continuous_state_vector()[0]))

    def DoCalcTimeDerivatives(self, context: Context, derivatives) -> None:
        q, qdot = context.get_continuous_state_vector().CopyToVector()
        F = self._F.Eval(context)[0]
        qddot = (F - self.c * qdot - self._contact(q)) / self.m
        derivatives.get_mutable_vector().SetFromVector([qdot, qddot])


def _settling_time(t: np.ndarray, e: np.ndarray, tol: float) -> float:
    """The first time after which |e| < tol for the rest of the record (inf if never)."""
    bad = np.nonzero(np.abs(e) >= tol)[0]
    if bad.size == 0:
        return float(t[0])
    if bad[-1] + 1 >= t.size:
        return float("inf")
    return float(t[bad[-1] + 1])


# ----------------------------------------------------------------------------------------------------------
# Defaults, YAML, validation
# ----------------------------------------------------------------------------------------------------------


def test_defaults_match_spec_table():
    """docs/adaptation-law.md's table, transcribed: (initial, k1, k2) per gain and the weights of r."""
    p = PositionLawParams()
    assert (p.W_p, p.W_v) == (1.0, 0.0882)
    expected = {
        "d_p": (0.0, 2.30e5, 241.0),
        "K_pp": (444.0, 2.17e6, 0.0),
        "K_vp": (1130.0, 6.85e4, 0.0),
        "C": (0.0, 9.88e3, 0.0),
        "B": (0.0, 3.60e6, 0.0),
        "A": (0.0, 3.83e4, 0.0),
    }
    for name, value in expected.items():
        g = getattr(p, name)
        assert (g.initial, g.k1, g.k2) == value, name
    f = ForceLawParams()
    assert (f.W_pf, f.W_If) == (1.0, 11.6)
    expected = {
        "d_f": (0.0, 19.2, 0.0),
        "K_I": (29.6, 3.53, 0.0),
        "K_pf": (3.20, 0.331, 0.0),
        "K_vf": (585.0, 0.0, 0.0),
    }
    for name, value in expected.items():
        g = getattr(f, name)
        assert (g.initial, g.k1, g.k2) == value, name
    c = ConstraintLawParams()
    assert (c.W_p, c.W_v) == (1.0, 0.1)
    expected = {
        "d_p": (0.0, 1000.0, 0.0),
        "K_pp": (2000.0, 0.0, 0.0),
        "K_vp": (400.0, 0.0, 0.0),
        "C": (0.0, 0.0, 0.0),
        "B": (0.0, 0.0, 0.0),
        "A": (0.0, 0.0, 0.0),
    }
    for name, value in expected.items():
        g = getattr(c, name)
        assert (g.initial, g.k1, g.k2) == value, name
    # Defaults are per instance, not shared.
    p.K_pp.k1 = 1.0
    assert PositionLawParams().K_pp.k1 == 2.17e6


@pytest.mark.parametrize(
    "params",
    [
        PositionLawParams(K_pp=AdaptiveGain(initial=1.0, k1=2.0, k2=3.0, initial_values=[1.0, 2.0])),
        ConstraintLawParams(W_v=0.3),
        ForceLawParams(W_If=2.5, K_vf=AdaptiveGain(initial=100.0, k1=1.0)),
        DesiredTrajectoryParams(x0=[1.0, 2.0], A0=[0.8], omega=[1.25], P_d=[10.0], Pdot_d=[0.5]),
    ],
    ids=lambda p: type(p).__name__,
)
def test_yaml_round_trip(params):
    text = yaml_dump_typed(params)
    loaded = yaml_load_typed(schema=type(params), data=text)
    assert loaded == params
    assert type(loaded) is type(params)


def test_yaml_partial_keeps_defaults():
    loaded = yaml_load_typed(schema=PositionLawParams, data="W_v: 0.2\nK_pp: {k2: 5}\n")
    assert loaded.W_v == 0.2
    assert (loaded.K_pp.initial, loaded.K_pp.k1, loaded.K_pp.k2) == (444.0, 2.17e6, 5.0)
    assert loaded.B == PositionLawParams().B
    loaded = yaml_load_typed(schema=ConstraintLawParams, data="d_p: {k1: 10}\n")
    assert loaded.K_pp.initial == 2000.0 and loaded.d_p.k1 == 10.0 and loaded.W_v == 0.1


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: PositionLawParams(K_pp=AdaptiveGain(444.0, -1.0)), "K_pp.k1"),
        (lambda: PositionLawParams(B=AdaptiveGain(0.0, 1.0, -2.0)), "B.k2"),
        (lambda: PositionLawParams(W_p=0.0), "W_p"),
        (lambda: PositionLawParams(W_v=-0.1), "W_v"),
        (lambda: PositionLawParams(C=AdaptiveGain(float("nan"))), "C.initial"),
        (lambda: ConstraintLawParams(W_v=float("inf")), "W_v"),
        (lambda: ForceLawParams(W_pf=-1.0), "W_pf"),
        (lambda: ForceLawParams(W_If=float("nan")), "W_If"),
        (lambda: ForceLawParams(d_f=AdaptiveGain(0.0, -19.2)), "d_f.k1"),
        (
            lambda: PositionLawParams(A=AdaptiveGain(initial_values=[1.0, float("inf")])),
            "A.initial_values[1]",
        ),
    ],
)
def test_bad_params_raise_naming_field(make, field):
    with pytest.raises(
        ValueError, match=r"(Position|Constraint|Force)LawParams\." + re.escape(field) + " = "
    ):
        make()


def test_bad_yaml_params_caught_at_construction():
    """YAML loading bypasses __post_init__, so the systems validate again."""
    params = yaml_load_typed(schema=ForceLawParams, data="K_pf: {k1: -0.5}\n")
    with pytest.raises(ValueError, match=r"ForceLawParams\.K_pf\.k1 = -0\.5"):
        AdaptiveForceController(1, params)
    params = yaml_load_typed(schema=PositionLawParams, data="W_p: 0\n")
    with pytest.raises(ValueError, match=r"PositionLawParams\.W_p = 0\.0"):
        AdaptiveCartesianController(1, 1, position_params=params)


def test_bad_sizes_raise():
    with pytest.raises(ValueError, match="l = 0"):
        AdaptivePositionController(0)
    with pytest.raises(ValueError, match="r = -1"):
        AdaptiveConstraintController(-1)
    with pytest.raises(ValueError, match="j = -1"):
        AdaptiveCartesianController(1, -1)
    with pytest.raises(ValueError, match=r"l \+ j ≥ 1"):
        AdaptiveCartesianController(0, 0)  # a pure position (j = 0) or force (l = 0) task is fine
    with pytest.raises(ValueError, match=r"l = 1\.5"):
        AdaptiveCartesianController(1.5, 1)
    with pytest.raises(ValueError, match="period = 0"):
        AdaptiveForceController(1, period=0.0)
    bad = PositionLawParams(K_vp=AdaptiveGain(1.0, initial_values=[1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match=r"PositionLawParams\.K_vp\.initial_values .* 3 entries"):
        AdaptivePositionController(2, bad)
    bad = ForceLawParams(d_f=AdaptiveGain(initial_values=[1.0, 2.0, 3.0, 4.0]))
    with pytest.raises(ValueError, match=r"ForceLawParams\.d_f\.initial_values"):
        AdaptiveForceController(2, bad)  # a d takes exactly j values
    with pytest.raises(TypeError):
        AdaptivePositionController(1, ForceLawParams())


# ----------------------------------------------------------------------------------------------------------
# The laws, step by step through a Drake Context
# ----------------------------------------------------------------------------------------------------------


def _frozen_position(size: int) -> PositionLawParams:
    """Rates zero, every initial gain non-zero (full matrices for size 2, so couplings are exercised)."""
    full = [[5.0 + a - 2 * b for b in range(size)] for a in range(size)]
    return PositionLawParams(
        W_p=1.7,
        W_v=0.3,
        d_p=AdaptiveGain(initial_values=[3.0 - a for a in range(size)]),
        K_pp=AdaptiveGain(initial_values=[444.0 + 10 * a for a in range(size)]),
        K_vp=AdaptiveGain(initial=1130.0),
        C=AdaptiveGain(initial_values=[v for row in full for v in row]),
        B=AdaptiveGain(initial=-7.0),
        A=AdaptiveGain(initial=12.0),
    )


@pytest.mark.parametrize("size", [1, 2])
def test_frozen_rates_give_fixed_gain_pd_feedforward(size):
    """k1 = k2 = δ1 = δ2 = 0: (4), (19), (5), (6) are fixed-gain PD + feed-forward, formula by hand."""
    rng = np.random.default_rng(3)
    params = _frozen_position(size)
    Kpp = np.diag([444.0 + 10 * a for a in range(size)])
    Kvp = 1130.0 * np.eye(size)
    C = np.array([[5.0 + a - 2 * b for b in range(size)] for a in range(size)])
    B, A = -7.0 * np.eye(size), 12.0 * np.eye(size)
    d = np.array([3.0 - a for a in range(size)])
    force = ForceLawParams(
        d_f=AdaptiveGain(initial=0.7),
        K_I=AdaptiveGain(initial=29.6),
        K_pf=AdaptiveGain(initial=3.2),
        K_vf=AdaptiveGain(initial=585.0),
    )
    pos = AdaptivePositionController(size, params)
    con = AdaptiveConstraintController(size, params)
    frc = AdaptiveForceController(size, force)
    cart = AdaptiveCartesianController(size, size, params, force)
    contexts = {s: s.CreateDefaultContext() for s in (pos, con, frc, cart)}
    int_E = np.zeros(size)
    for k in range(6):
        x_d, xdot_d, xddot_d, x, xdot = (rng.normal(size=size) for _ in range(5))
        P_d, P, zdot = 10.0 + rng.normal(size=size), 9.0 + rng.normal(size=size), rng.normal(size=size)
        F_p = d + Kpp @ (x_d - x) + Kvp @ (xdot_d - xdot) + C @ x_d + B @ xdot_d + A @ xddot_d
        F_f = 0.7 + 29.6 * int_E + 3.2 * (P_d - P) - 585.0 * zdot + P_d
        int_E = int_E + H * (P_d - P)
        p_in = dict(zip(POSITION_INPUTS, (x_d, xdot_d, xddot_d, x, xdot), strict=True))
        c_in = dict(zip(CONSTRAINT_INPUTS, (x_d, xdot_d, xddot_d, x, xdot), strict=True))
        f_in = {"P_d": P_d, "P": P, "zdot": zdot}
        s_pos = _step(pos, contexts[pos], p_in, k)
        s_con = _step(con, contexts[con], c_in, k)
        s_frc = _step(frc, contexts[frc], f_in, k)
        s_cart = _step(cart, contexts[cart], {**p_in, **f_in}, k)
        np.testing.assert_allclose(pos.GetOutputPort("F_p").Eval(contexts[pos]), F_p, rtol=1e-13)
        np.testing.assert_allclose(con.GetOutputPort("F_c").Eval(contexts[con]), F_p, rtol=1e-13)
        np.testing.assert_allclose(frc.GetOutputPort("F_f").Eval(contexts[frc]), F_f, rtol=1e-13)
        np.testing.assert_allclose(
            cart.GetOutputPort("F").Eval(contexts[cart]), np.concatenate((F_p, F_f)), rtol=1e-13
        )
        np.testing.assert_allclose(s_frc["int_E_f"], int_E, rtol=1e-13)
        for state in (s_pos, s_con, s_cart):
            np.testing.assert_array_equal(state["K_pp"], Kpp)
            np.testing.assert_array_equal(state["C"], C)
            np.testing.assert_array_equal(state["d_p"][:, 0], d)
        np.testing.assert_array_equal(s_cart["K_vf"], 585.0 * np.eye(size))


@pytest.mark.parametrize("size", [1, 2])
def test_position_gain_trajectory_is_forward_euler(size):
    """Scripted errors: F_p, every gain K_k and integral I_{k+1} equal the hand-computed Euler sequence."""
    rng = np.random.default_rng(11)
    params = PositionLawParams(
        W_v=0.2,
        K_vp=AdaptiveGain(initial=1130.0, k1=6.85e4, k2=50.0),  # exercise k2 on a matrix gain
        C=AdaptiveGain(initial_values=[1.0 + a for a in range(size)], k1=9.88e3, k2=3.0),
    )
    sequence = _random_sequence(rng, POSITION_INPUTS, size, 25)
    expected = _reference_tracking(params, size, sequence, POSITION_INPUTS)
    system = AdaptivePositionController(size, params)
    context = system.CreateDefaultContext()
    for k, (inputs, (u, K, I)) in enumerate(zip(sequence, expected, strict=True)):
        state = _step(system, context, inputs, k)
        np.testing.assert_allclose(system.GetOutputPort("F_p").Eval(context), u, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(state["F_p"], u, rtol=1e-12, atol=1e-9)
        for name in TRACKING_GAINS:
            np.testing.assert_allclose(state[name], K[name], rtol=1e-12, atol=1e-9, err_msg=f"{name}, k={k}")
            np.testing.assert_allclose(state[f"I_{name}"], I[name], rtol=1e-12, atol=1e-15, err_msg=name)
    # The adaptation did something measurable (a test that cannot fail otherwise would be worthless).
    assert np.abs(state["K_pp"] - 444.0 * np.eye(size)).max() > 1.0


@pytest.mark.parametrize("size", [1, 2])
def test_leakage_is_the_sigma_modification(size):
    """With leakage σ the integrals follow I_{k+1} = (1 − hσ) I_k + h r σᵀ (hand-computed), and under a
    constant error they stay bounded at r sᵀ/σ where the paper's law (σ = 0) grows without bound."""
    rng = np.random.default_rng(3)
    params = PositionLawParams(leakage=50.0)
    sequence = _random_sequence(rng, POSITION_INPUTS, size, 25)
    expected = _reference_tracking(params, size, sequence, POSITION_INPUTS)
    system = AdaptivePositionController(size, params)
    context = system.CreateDefaultContext()
    for k, (inputs, (u, _K, I)) in enumerate(zip(sequence, expected, strict=True)):
        state = _step(system, context, inputs, k)
        np.testing.assert_allclose(state["F_p"], u, rtol=1e-12, atol=1e-9)
        for name in TRACKING_GAINS:
            np.testing.assert_allclose(state[f"I_{name}"], I[name], rtol=1e-12, atol=1e-15, err_msg=name)
    # A constant error E = 1 mm: the σ-modified integral of d tends to r/σ; without leakage it is h·k·r.
    constant = {n: np.zeros(size) for n in POSITION_INPUTS}
    constant["x_d"] = np.full(size, 1e-3)
    for sigma in (0.0, 50.0):
        system = AdaptivePositionController(size, PositionLawParams(leakage=sigma))
        context = system.CreateDefaultContext()
        for k in range(2000):
            state = _step(system, context, constant, k)
        if sigma:
            np.testing.assert_allclose(state["I_d_p"][:, 0], 1e-3 / sigma, rtol=1e-3)
        else:
            np.testing.assert_allclose(state["I_d_p"][:, 0], 2000 * H * 1e-3, rtol=1e-12)
    with pytest.raises(ValueError, match="leakage"):
        AdaptivePositionController(size, PositionLawParams(leakage=-1.0))
    with pytest.raises(ValueError, match="leakage"):
        AdaptivePositionController(size, PositionLawParams(leakage=2000.0))  # hσ ≥ 1


def test_constraint_gain_trajectory_is_forward_euler():
    """(19) is the same law with its own defaults on its own ports (r = 2)."""
    rng = np.random.default_rng(5)
    params = ConstraintLawParams()
    sequence = _random_sequence(rng, CONSTRAINT_INPUTS, 2, 20)
    expected = _reference_tracking(params, 2, sequence, CONSTRAINT_INPUTS)
    system = AdaptiveConstraintController(2)
    context = system.CreateDefaultContext()
    for k, (inputs, (u, K, _)) in enumerate(zip(sequence, expected, strict=True)):
        state = _step(system, context, inputs, k)
        np.testing.assert_allclose(system.GetOutputPort("F_c").Eval(context), u, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(state["d_p"], K["d_p"], rtol=1e-12, atol=1e-12)
    assert np.abs(state["d_p"]).max() > 1e-3  # δ1 = 1000 moved d_c
    np.testing.assert_array_equal(state["K_pp"], 2000.0 * np.eye(2))  # k1 = 0 keeps K_pc frozen


@pytest.mark.parametrize("size", [1, 2])
def test_force_gain_trajectory_is_forward_euler(size):
    rng = np.random.default_rng(7)
    params = ForceLawParams(K_pf=AdaptiveGain(initial=3.2, k1=0.331, k2=0.05), K_vf=AdaptiveGain(585.0, 2.0))
    sequence = [
        {"P_d": rng.normal(10.0, 0.5, size), "P": rng.normal(9.0, 2.0, size), "zdot": rng.normal(size=size)}
        for _ in range(25)
    ]
    expected = _reference_force(params, size, sequence)
    system = AdaptiveForceController(size, params)
    context = system.CreateDefaultContext()
    for k, (inputs, (u, K, I, X)) in enumerate(zip(sequence, expected, strict=True)):
        state = _step(system, context, inputs, k)
        np.testing.assert_allclose(system.GetOutputPort("F_f").Eval(context), u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(state["int_E_f"], X, rtol=1e-13, atol=1e-15)
        for name in FORCE_GAINS:
            np.testing.assert_allclose(state[name], K[name], rtol=1e-12, atol=1e-12, err_msg=f"{name}, k={k}")
            np.testing.assert_allclose(state[f"I_{name}"], I[name], rtol=1e-12, atol=1e-15, err_msg=name)
    assert np.abs(state["K_I"] - 29.6 * np.eye(size)).max() > 1e-6


def test_cartesian_equals_separate_laws_with_l2_j1():
    """(6) with l = 2, j = 1: port and state sizes follow l, j; F = [F_p; F_f] of the separate laws."""
    l, j = 2, 1
    cart = AdaptiveCartesianController(l, j)
    pos, frc = AdaptivePositionController(l), AdaptiveForceController(j)
    for name in POSITION_INPUTS:
        assert cart.GetInputPort(name).size() == l
    for name in FORCE_INPUTS:
        assert cart.GetInputPort(name).size() == j
    assert cart.num_input_ports() == 8
    sizes = {cart.get_output_port(i).get_name(): cart.get_output_port(i).size() for i in range(4)}
    n_pos, n_frc = l + 2 * l * (1 + 5 * l), j + j + 2 * j * (1 + 3 * j)
    assert sizes == {"F": 3, "F_p": 2, "F_f": 1, "adaptive_state": n_pos + n_frc}
    assert pos.GetOutputPort("adaptive_state").size() == n_pos
    assert frc.GetOutputPort("adaptive_state").size() == n_frc
    state = cart.unpack_adaptive_state(np.zeros(n_pos + n_frc))
    assert state["K_pp"].shape == (2, 2) and state["d_p"].shape == (2, 1) and state["K_I"].shape == (1, 1)

    rng = np.random.default_rng(2)
    contexts = [s.CreateDefaultContext() for s in (cart, pos, frc)]
    for k in range(15):
        p_in = {n: rng.normal(size=l) for n in POSITION_INPUTS}
        f_in = {"P_d": [10.0], "P": rng.normal(9.0, 1.0, j), "zdot": rng.normal(size=j)}
        _step(cart, contexts[0], {**p_in, **f_in}, k)
        _step(pos, contexts[1], p_in, k)
        _step(frc, contexts[2], f_in, k)
        F = cart.GetOutputPort("F").Eval(contexts[0])
        assert F.shape == (3,)
        np.testing.assert_array_equal(F[:2], pos.GetOutputPort("F_p").Eval(contexts[1]))
        np.testing.assert_array_equal(F[2:], frc.GetOutputPort("F_f").Eval(contexts[2]))
        np.testing.assert_array_equal(cart.GetOutputPort("F_p").Eval(contexts[0]), F[:2])
        np.testing.assert_array_equal(cart.GetOutputPort("F_f").Eval(contexts[0]), F[2:])


def test_forced_update_is_the_periodic_update():
    cart = AdaptiveCartesianController(1, 1)
    context = cart.CreateDefaultContext()
    for name in (*POSITION_INPUTS, *FORCE_INPUTS):
        cart.GetInputPort(name).FixValue(context, [0.3 if name.endswith("_d") else 0.1])
    forced = cart.AllocateDiscreteVariables()
    cart.CalcForcedDiscreteVariableUpdate(context, forced)
    periodic = cart.EvalUniquePeriodicDiscreteUpdate(context)
    np.testing.assert_array_equal(forced.get_vector(0).CopyToVector(), periodic.get_vector(0).CopyToVector())


def test_timing_output_held_without_delay():
    """Zero before the first update; over [t_k, t_{k+1}) the output is u_k computed from the inputs at t_k."""
    params = PositionLawParams()
    system = AdaptivePositionController(1, params)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    inputs = {"x_d": [1.1], "xdot_d": [0.2], "xddot_d": [-0.4], "x": [1.0], "xdot": [0.0]}
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, value)
    simulator.Initialize()
    F_p = system.GetOutputPort("F_p")
    assert F_p.Eval(context)[0] == 0.0
    # Sample 0 by hand: I_0 = 0, so K_0 = K(0) + k2 r_0 s_0ᵀ; only d_p has k2 ≠ 0.
    E, Edot = 0.1, 0.2
    r = E + 0.0882 * Edot
    u0 = 241.0 * r + 444.0 * E + 1130.0 * Edot
    simulator.AdvanceTo(0.5 * H)
    assert F_p.Eval(context)[0] == pytest.approx(u0, rel=1e-14)
    simulator.AdvanceTo(0.999 * H)
    assert F_p.Eval(context)[0] == pytest.approx(u0, rel=1e-14)
    # Sample 1: I_1 = h r σ_0ᵀ with σ = [1, E, Ė, x_d, ẋ_d, ẍ_d].
    sigma = np.array([1.0, E, Edot, 1.1, 0.2, -0.4])
    k1 = np.array([2.30e5, 2.17e6, 6.85e4, 9.88e3, 3.60e6, 3.83e4])
    K1 = (
        np.array([0.0, 444.0, 1130.0, 0.0, 0.0, 0.0])
        + k1 * H * r * sigma
        + np.array([241.0, 0, 0, 0, 0, 0]) * r
    )
    simulator.AdvanceTo(1.5 * H)
    assert F_p.Eval(context)[0] == pytest.approx(K1 @ sigma, rel=1e-13)
    assert u0 != pytest.approx(K1 @ sigma)


# ----------------------------------------------------------------------------------------------------------
# Closed loop with 1-DOF plants unknown to the controller
# ----------------------------------------------------------------------------------------------------------


def _position_loop(m: float, c: float, x0: float, x_target: float):
    builder = DiagramBuilder()
    trajectory = builder.AddSystem(
        DesiredTrajectory(1, 1, DesiredTrajectoryParams(x0=[x_target], A0=[0.0], omega=[0.0]))
    )
    controller = builder.AddSystem(AdaptivePositionController(1))
    plant = builder.AddSystem(_Mass1Dof(m, c))
    for name in ("x_d", "xdot_d", "xddot_d"):
        builder.Connect(trajectory.GetOutputPort(name), controller.GetInputPort(name))
    for name in ("x", "xdot"):
        builder.Connect(plant.GetOutputPort(name), controller.GetInputPort(name))
    builder.Connect(controller.GetOutputPort("F_p"), plant.get_input_port(0))
    logger = LogVectorOutput(plant.GetOutputPort("x"), builder, publish_period=H)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()).SetContinuousState([x0, 0.0])
    return simulator, logger


@pytest.mark.parametrize("m, c, t_measured, t_bound", [(10.0, 40.0, 0.160, 0.20), (40.0, 40.0, 0.277, 0.32)])
def test_position_closed_loop_converges(m, c, t_measured, t_bound):
    """Mass–damper m ẍ = F − c ẋ, at rest at 1.0 m, commanded to 1.1 m (a 10 % step)."""
    simulator, logger = _position_loop(m, c, x0=1.0, x_target=1.1)
    simulator.AdvanceTo(2.0)
    log = logger.FindLog(simulator.get_context())
    t, e = log.sample_times(), 1.1 - log.data()[0]
    t_settle = _settling_time(t, e, 0.011)
    assert t_settle < t_bound, f"|E_p| < 1 % of x_d after {t_settle:.3f} s (measured {t_measured} s)"
    assert t_settle > 0.05, "a 10 cm step on a real mass cannot settle instantly"
    assert np.abs(e[t > 1.5]).max() < 1e-5, "E_p must keep converging, not just cross the band"


def test_force_closed_loop_converges():
    """Mass on a spring wall m z̈ = F − c ż − k max(0, z), m = 10 kg, c = 40 N·s/m, k = 1e4 N/m.

    Starts at rest pressing with P = 9 N; P_d = 10 N (a 10 % step).
    """
    m, c, k = 10.0, 40.0, 1e4
    builder = DiagramBuilder()
    trajectory = builder.AddSystem(DesiredTrajectory(1, 1, DesiredTrajectoryParams(P_d=[10.0])))
    controller = builder.AddSystem(AdaptiveForceController(1))
    plant = builder.AddSystem(_Mass1Dof(m, c, k))
    builder.Connect(trajectory.GetOutputPort("P_d"), controller.GetInputPort("P_d"))
    builder.Connect(plant.GetOutputPort("P"), controller.GetInputPort("P"))
    builder.Connect(plant.GetOutputPort("xdot"), controller.GetInputPort("zdot"))
    builder.Connect(controller.GetOutputPort("F_f"), plant.get_input_port(0))
    logger = LogVectorOutput(plant.GetOutputPort("P"), builder, publish_period=H)
    simulator = Simulator(builder.Build())
    plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()).SetContinuousState([9.0 / k, 0.0])
    simulator.AdvanceTo(2.0)
    log = logger.FindLog(simulator.get_context())
    t, P = log.sample_times(), log.data()[0]
    e = 10.0 - P
    t_settle = _settling_time(t, e, 0.1)
    assert t_settle < 0.12, f"|E_f| < 1 % of P_d after {t_settle:.3f} s (measured 0.094 s)"
    assert t_settle > 0.02
    assert P.min() > 8.9, "contact must not be lost"
    assert np.abs(e[t > 1.5]).max() < 1e-4, "E_f must keep converging"


def _cartesian_loop():
    """(6) on two decoupled 1-DOF plants: position mass–damper and force mass–spring; sim-1-like profile."""
    builder = DiagramBuilder()
    params = DesiredTrajectoryParams(x0=[1.0], A0=[0.1], omega=[5.0], P_d=[10.0], Pdot_d=[2.0])
    trajectory = builder.AddSystem(DesiredTrajectory(1, 1, params))
    controller = builder.AddSystem(AdaptiveCartesianController(1, 1))
    position_plant = builder.AddSystem(_Mass1Dof(10.0, 40.0, q0=1.0))
    force_plant = builder.AddSystem(_Mass1Dof(10.0, 40.0, 1e4, q0=9e-4))
    for name in ("x_d", "xdot_d", "xddot_d", "P_d"):
        builder.Connect(trajectory.GetOutputPort(name), controller.GetInputPort(name))
    for name in ("x", "xdot"):
        builder.Connect(position_plant.GetOutputPort(name), controller.GetInputPort(name))
    builder.Connect(force_plant.GetOutputPort("P"), controller.GetInputPort("P"))
    builder.Connect(force_plant.GetOutputPort("xdot"), controller.GetInputPort("zdot"))
    builder.Connect(controller.GetOutputPort("F_p"), position_plant.get_input_port(0))
    builder.Connect(controller.GetOutputPort("F_f"), force_plant.get_input_port(0))
    F_log = LogVectorOutput(controller.GetOutputPort("F"), builder, publish_period=H)
    state_log = LogVectorOutput(controller.GetOutputPort("adaptive_state"), builder, publish_period=H)
    x_log = LogVectorOutput(position_plant.GetOutputPort("x"), builder, publish_period=H)
    return builder.Build(), (F_log, state_log, x_log)


def test_repeatable_runs_from_fresh_contexts():
    diagram, loggers = _cartesian_loop()
    runs = []
    for _ in range(2):
        simulator = Simulator(diagram, diagram.CreateDefaultContext())
        simulator.AdvanceTo(0.5)
        runs.append([log.FindLog(simulator.get_context()) for log in loggers])
    for first, second in zip(*runs, strict=True):
        np.testing.assert_array_equal(first.sample_times(), second.sample_times())
        np.testing.assert_array_equal(first.data(), second.data())
    F = runs[0][0].data()
    assert F.shape == (2, 501) and np.abs(F).max() > 1.0  # the logs hold a real run
    # The position tracks the moving profile x_d = 1.1 − 0.1 cos 5t within a millimetre.
    t, x = runs[0][2].sample_times(), runs[0][2].data()[0]
    e_max = np.abs(1.1 - 0.1 * np.cos(5.0 * t) - x).max()
    assert e_max < 1e-3, f"max |E_p| = {e_max:.2e} m (measured 5.3e-4 m)"


def test_orientation_gains_are_unpacked_under_their_own_names():
    """With position and orientation rows the two tracking laws' gains do not overwrite each other."""
    from rrc_drake.systems.adaptive import OrientationLawParams

    system = AdaptiveCartesianController(
        5, 1, PositionLawParams(), ForceLawParams(), 1e-3, OrientationLawParams(), num_orientation=3
    )
    state = system.unpack_adaptive_state(system.initial_state)
    np.testing.assert_array_equal(state["K_pp"], 444.0 * np.eye(2))  # the position law's K(0), l_p = 2
    np.testing.assert_array_equal(state["o_K_pp"], 300.0 * np.eye(3))  # the orientation law's, l_o = 3
    assert state["F_p"].shape == (2,) and state["F_o"].shape == (3,) and state["F_f"].shape == (1,)
    assert state["K_I"].shape == (1, 1) and "o_K_I" not in state
