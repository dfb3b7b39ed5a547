"""What the controller measures: the plant's joint state and contact force, with sensor noise and delay.

A real robot's controller never sees the plant's state: it sees encoders and a force sensor, with noise and
latency. :func:`AddMeasurements` puts that between the plant and the controller, in Drake's own (C++)
systems, so it costs no Python callback per sample:

    plant.state ──► (+ RandomSource·σ_q,σ_q̇) ──► DiscreteTimeDelay(d) ──► measured joint state
    plant.contact_results ──► DiscreteTimeDelay(d) (abstract) ──► measured contact results
    RandomSource·σ_P ──► force noise, added to P by the force sensor's consumer (the controller)

Noise is white Gaussian, sampled at the controller period (one value per sample), from ``RandomSource``
systems whose state lives in the Context: :func:`initialize_measurements` seeds it with ``seed``
(``Diagram.SetRandomContext``), so a run is deterministic per seed. The delay holds the measurements for
``delay_samples`` controller periods (0: none); it starts full of the initial measurement. The runtime
monitor and the loggers of the physical signals read the plant itself, never the measurements.
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort, System
from pydrake.systems.primitives import (
    Adder,
    DiscreteTimeDelay,
    MatrixGain,
    RandomSource,
    ZeroOrderHold,
)

from rrc_drake.plant.arm_and_wall import ArmAndWall


@dataclass
class SensorConfig:
    """Sensor noise and delay (a physical variation; the controllers are not told).

    Attributes:
        force_noise_std: σ of the force sensor's noise [N], per force axis.
        joint_position_noise_std: σ of the encoders' noise on θ [rad].
        joint_velocity_noise_std: σ of the noise on θ̇ [rad/s].
        delay_samples: the measurements reach the controller this many controller periods late (≥ 0).
        seed: the random generator's seed (a run is deterministic per seed).
    """

    force_noise_std: float = 0.0
    joint_position_noise_std: float = 0.0
    joint_velocity_noise_std: float = 0.0
    delay_samples: int = 0
    seed: int = 0

    def validate(self) -> None:
        for name in ("force_noise_std", "joint_position_noise_std", "joint_velocity_noise_std"):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not (ok and value >= 0):
                raise ValueError(f"sensors.{name} must be a number ≥ 0, got {value!r}")
        for name in ("delay_samples", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"sensors.{name} must be an integer ≥ 0, got {value!r}")

    @property
    def has_noise(self) -> bool:
        return bool(self.force_noise_std or self.joint_position_noise_std or self.joint_velocity_noise_std)


class Measurements(NamedTuple):
    """The ports the controller reads (see the module docstring) and the systems to initialize."""

    joint_state: OutputPort
    contact_results: OutputPort
    force_noise: OutputPort | None  # None without force noise or without a force subspace
    joint_delay: System | None
    contact_delay: System | None
    trivial: bool  # no noise on the joint state and no delay: the plant's own ports

    @property
    def noisy(self) -> bool:
        return not self.trivial or self.force_noise is not None


def _noise(builder: DiagramBuilder, name: str, stds: np.ndarray, period: float) -> OutputPort:
    """σ ⊙ w, w ~ N(0, I) sampled every ``period``."""
    source = builder.AddNamedSystem(
        f"{name}_noise_source", RandomSource(RandomDistribution.kGaussian, len(stds), period)
    )
    gain = builder.AddNamedSystem(f"{name}_noise", MatrixGain(np.diag(stds)))
    builder.Connect(source.get_output_port(), gain.get_input_port())
    return gain.get_output_port()


def _delay(period: float, d: int, model) -> System:
    """A latency of d ≥ 1 controller samples: the controller's update at t_k reads the value sampled at
    t_{k−d}. A system updated at t_k is read at t_k before its own update, which adds one sample: d = 1 is a
    ZeroOrderHold, d ≥ 2 a DiscreteTimeDelay of d − 1 steps. ``model``: a vector size or an AbstractValue.
    """
    if d == 1:
        return ZeroOrderHold(period, model)
    return DiscreteTimeDelay(period, d - 1, model)


def AddMeasurements(
    builder: DiagramBuilder, arm: ArmAndWall, config: SensorConfig, period: float, j: int
) -> Measurements:
    """Adds the measurement chain of the module docstring; with no noise and no delay it adds nothing and
    returns the plant's own ports."""
    config.validate()
    plant = arm.plant
    n = plant.num_velocities()
    state = plant.get_state_output_port(arm.model_instance)
    contact = plant.get_contact_results_output_port()
    q_std, v_std = config.joint_position_noise_std, config.joint_velocity_noise_std
    if q_std or v_std:
        adder = builder.AddNamedSystem("encoder_noise_adder", Adder(2, 2 * n))
        builder.Connect(state, adder.get_input_port(0))
        stds = np.concatenate([np.full(n, float(q_std)), np.full(n, float(v_std))])
        builder.Connect(_noise(builder, "encoder", stds, period), adder.get_input_port(1))
        state = adder.get_output_port()
    force_noise = None
    if config.force_noise_std and j:
        force_noise = _noise(builder, "force", np.full(j, float(config.force_noise_std)), period)
    joint_delay = contact_delay = None
    if config.delay_samples:
        joint_delay = builder.AddNamedSystem("joint_state_delay", _delay(period, config.delay_samples, 2 * n))
        builder.Connect(state, joint_delay.get_input_port())
        state = joint_delay.get_output_port()
        contact_delay = builder.AddNamedSystem(
            "contact_results_delay", _delay(period, config.delay_samples, contact.Allocate())
        )
        builder.Connect(contact, contact_delay.get_input_port())
        contact = contact_delay.get_output_port()
    trivial = not (q_std or v_std or config.delay_samples)
    return Measurements(state, contact, force_noise, joint_delay, contact_delay, trivial)


def initialize_measurements(
    diagram: Diagram, context: Context, measurements: Measurements, config: SensorConfig
) -> None:
    """Seeds the noise (before anything else is set: it randomizes the whole context)."""
    if config.has_noise:
        diagram.SetRandomContext(context, RandomGenerator(int(config.seed)))


def fill_delays(measurements: Measurements, context: Context, x0: np.ndarray) -> None:
    """Starts the joint-state delay full of the initial measurement x0 = [θ(0); 0] (not θ = 0)."""
    delay = measurements.joint_delay
    if delay is not None:
        sub = delay.GetMyMutableContextFromRoot(context)
        value = sub.get_mutable_discrete_state(0)
        value.SetFromVector(np.tile(x0, len(value.get_value()) // len(x0)))
