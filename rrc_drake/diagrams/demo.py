"""Interim main job until the reproduction lands: a passive plant-only run of the arm against the wall."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from rrc_drake.diagrams.plant import AddArmAndWall, AddSensors


def run_passive_demo(out: str) -> None:
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder)
    sensors = AddSensors(builder, arm)
    zero = builder.AddNamedSystem("zero_torque", ConstantVectorSource(np.zeros(arm.plant.num_actuators())))
    builder.Connect(zero.get_output_port(), arm.plant.get_actuation_input_port())
    log = LogVectorOutput(sensors.force.GetOutputPort("P"), builder, 1e-3)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    pc = arm.plant.GetMyContextFromRoot(simulator.get_mutable_context())
    arm.plant.SetPositions(pc, [np.pi / 3, -2 * np.pi / 3, 2 * np.pi / 3, -2 * np.pi / 3 - 0.02])
    simulator.AdvanceTo(1.0)
    P = log.FindLog(simulator.get_context()).data()[0]
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "diagram.dot").write_text(diagram.GetGraphvizString())
    print(f"plant-only demo (the reproduction is not implemented yet): P from {P[0]:.2f} N to {P[-1]:.2f} N")
