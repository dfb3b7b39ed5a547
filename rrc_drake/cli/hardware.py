"""``rrc-drake control | sim-robot | hil``: the controller and a simulated robot on Drake's LCM Panda
protocol.

- ``control SCENARIO.yaml [--controller NAME] [--lcm URL] [--duration S] [--stats]``: the controller alone,
  in real time, against whatever publishes the status (drake-franka-driver on a real Panda, or ``sim-robot``).
- ``sim-robot SCENARIO.yaml [--lcm URL] [--duration S] [--out FILE.npz]``: the simulated robot, in real time,
  logging the truth (joint state, contact force).
- ``hil SCENARIO.yaml [--controller NAME] [--duration S]``: both on one ``memq://`` bus in one process, as
  fast as the machine runs, with the metrics next to ``simulate``'s.

Exit status as the other commands (0 complete, 2 bad input, 3 a safety stop or the monitor stopped the run,
130 Ctrl-C or SIGTERM); after a stop, Ctrl-C or SIGTERM the controller commands zero torque (10 times over
10 ms, hardware.controller_side.command_zero_torque) and sends nothing more. ``control`` warms its update up
before it subscribes (hardware.controller_side.warm_up) and prints a ready line.

Bad input is refused before any connection, with the lines ``simulate`` prints (the scenario's checks) and
the command line's own: ``--lcm`` (memq:// or udpm:// with a multicast group), ``--duration`` (at most the
scenario limit), ``--controller`` (a controller of the scenario, of kind ``paper``: the LCM path runs the
paper's controller only), ``sim-robot --out`` (a .npz file in a writable folder).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from rrc_drake.console import EXIT_DIVERGED, OneLineParser, one_line


def _parser(command: str) -> argparse.ArgumentParser:
    parser = OneLineParser(prog=f"rrc-drake {command}")
    parser.add_argument("scenario", help="scenario YAML file (its hardware section)")
    if command in ("control", "hil"):
        parser.add_argument("--controller", default=None, help="controller name (default: the first)")
    if command in ("control", "sim-robot"):
        parser.add_argument("--lcm", default=None, help="LCM URL (default: hardware.lcm_url)")
    parser.add_argument("--duration", type=float, default=None, help="[s] (default: the scenario's)")
    if command in ("control", "hil"):
        parser.add_argument("--stats", action="store_true", help="print the loop timing at the end")
    if command == "hil":
        parser.add_argument(
            "--realtime", action="store_true", help="pace the run at real time (for meaningful --stats)"
        )
    if command == "sim-robot":
        parser.add_argument("--out", default=None, help="write the robot's truth logs to this .npz file")
    return parser


def _options(args, controllers: dict, status_period: float) -> list[str]:
    """The command line's own problems (module docstring), one line each, before any connection."""
    from rrc_drake.scenario.hardware import lcm_url_problem
    from rrc_drake.scenario.schema import MAX_DURATION_S

    problems = []
    lcm = getattr(args, "lcm", None)
    if lcm is not None and (problem := lcm_url_problem(lcm)):
        problems.append(f"--lcm: {problem}")
    d = args.duration
    if d is not None and not (np.isfinite(d) and 0 < d <= MAX_DURATION_S):
        problems.append(f"--duration: a number of seconds in (0, {MAX_DURATION_S:g}], got {d!r}")
    name = getattr(args, "controller", None)
    if name is not None and name not in controllers:
        problems.append(f"--controller: no controller {name!r}; the scenario has {', '.join(controllers)}")
    elif args.command in ("control", "hil"):
        name = name or next(iter(controllers))
        c = controllers[name]
        if c.kind != "paper":
            problems.append(
                f"controllers.{name}.kind: the robot path runs the paper's controller (kind 'paper') only; "
                f"{c.kind!r} runs in rrc-drake simulate"
            )
        if c.period != status_period:  # the controller updates once per robot status
            problems.append(
                f"hardware.status_period = {status_period:g} s must equal controllers.{name}.period "
                f"({c.period:g} s): on the robot the controller updates once per status"
            )
    out = getattr(args, "out", None)
    if out is not None:
        path = Path(out)
        if path.suffix != ".npz" or path.is_dir():
            problems.append(f"--out: a .npz file path for the robot's logs, got {out!r}")
        elif not path.parent.is_dir() or not os.access(path.parent, os.W_OK):
            problems.append(
                f"--out {out!r}: its folder {str(path.parent)!r} does not exist or is not writable"
            )
    return problems


def _load(args):
    from rrc_drake.checks.input import LoadChecked
    from rrc_drake.scenario.errors import ScenarioError
    from rrc_drake.scenario.loading import ReadScenario

    scenario = ReadScenario(filename=args.scenario)
    problems = _options(args, scenario.controllers, scenario.hardware.status_period)
    if problems:
        raise ScenarioError(*problems)
    if getattr(args, "lcm", None) is not None:
        scenario.hardware.lcm_url = args.lcm
    if args.duration is not None:
        scenario.duration = args.duration
    name = getattr(args, "controller", None) or next(iter(scenario.controllers))
    # The checks simulate runs (the stability check of the robot's loop is not yet one of them).
    checked = LoadChecked(scenario, stability=False)
    return checked.scenario, name, checked.theta0


def _stopped(reason: str, t: float) -> int:
    print(one_line(f"rrc-drake: stopped at t = {t:.3f} s: {reason}; zero torque commanded"), file=sys.stderr)
    return EXIT_DIVERGED


def _control(args) -> int:
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmInterfaceSystem

    from rrc_drake.hardware.controller_side import (
        MakeControllerSide,
        advance_safely,
        command_zero_torque,
        warm_up,
    )

    scenario, name, theta0 = _load(args)
    hw = scenario.hardware
    seconds = warm_up(scenario, name, theta0)  # before it listens: the first updates are not late
    print(
        f"rrc-drake control: ready in {seconds:.2f} s (controller {name!r} built, its update run on a "
        f"resting status at θ(0)); waiting up to {hw.wait_for_status:g} s for {hw.status_channel} on "
        f"{hw.lcm_url}",
        flush=True,
    )
    lcm = DrakeLcm(scenario.hardware.lcm_url)
    side = MakeControllerSide(scenario, name, theta0, lcm, wait_for_status=scenario.hardware.wait_for_status)
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm_bus", LcmInterfaceSystem(lcm))
    builder.AddSystem(side.diagram)
    simulator = Simulator(builder.Build())
    simulator.set_target_realtime_rate(1.0)
    no_robot = f"no status on {hw.status_channel} within {hw.wait_for_status:g} s"
    try:
        simulator.Initialize()  # Drake's LcmSubscriberSystem waits for the first status here
    except RuntimeError as e:
        if "Timed out" not in str(e):
            raise
        command_zero_torque(side)
        return _stopped(no_robot, 0.0)
    if not side.stats.last_arrival:
        command_zero_torque(side)
        return _stopped(no_robot, 0.0)
    reason, t = advance_safely(simulator, side, scenario.duration)
    if args.stats:
        print(json.dumps(side.stats.summary(side.control.period), indent=1))
    return _stopped(reason, t) if reason else 0


def _sim_robot(args) -> int:
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.lcm import LcmInterfaceSystem

    from rrc_drake.hardware.robot_side import MakeRobotSide, set_robot_initial_state
    from rrc_drake.scenario.schema import FAST_SIMULATOR
    from rrc_drake.simulation.simulate import apply_simulator_settings

    scenario, _name, theta0 = _load(args)
    lcm = DrakeLcm(scenario.hardware.lcm_url)
    robot = MakeRobotSide(scenario, lcm, theta0)
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm_bus", LcmInterfaceSystem(lcm))
    builder.AddSystem(robot.diagram)
    simulator = Simulator(builder.Build())
    apply_simulator_settings(simulator, FAST_SIMULATOR)
    simulator.set_target_realtime_rate(1.0)
    context = simulator.get_mutable_context()
    set_robot_initial_state(robot, context, scenario, theta0)
    try:
        simulator.Initialize()
        simulator.AdvanceTo(scenario.duration)
    finally:
        if args.out:
            logs = {}
            for key, logger in robot.loggers.items():
                log = logger.FindLog(context)
                logs[f"{key}_t"], logs[key] = log.sample_times(), log.data().T
            np.savez(args.out, **logs)
    return 0


def _hil(args) -> int:
    from rrc_drake.diagrams.closed_loop import MakeClosedLoop
    from rrc_drake.hardware.hil import hil_run_result, run_hil, simulate_equivalent
    from rrc_drake.metrics import compute_metrics
    from rrc_drake.simulation.simulate import simulate_closed_loop

    scenario, name, theta0 = _load(args)
    start = time.perf_counter()
    run = run_hil(scenario, name, theta0, realtime_rate=1.0 if args.realtime else 0.0)
    hil = compute_metrics(hil_run_result(run, scenario, name), settle_time=scenario.settle_time)
    equivalent = simulate_equivalent(scenario, name)
    sim = compute_metrics(
        simulate_closed_loop(MakeClosedLoop(equivalent, name, theta0, fused=True), equivalent),
        settle_time=scenario.settle_time,
    )
    keys = [k for k in hil if k.startswith(("max_abs", "rms", "max_torque", "min_P")) and hil[k] is not None]
    print(f"{'metric':40s} {'hil (memq)':>12s} {'simulate':>12s}")
    for k in keys:
        print(f"{k:40s} {hil[k]:12.5g} {sim.get(k) or float('nan'):12.5g}")
    print(f"wall time {time.perf_counter() - start:.1f} s; status {run.status}")
    if args.stats:
        print(json.dumps(run.controller.stats.summary(run.controller.control.period), indent=1))
    if run.reason:
        return _stopped(run.reason, run.stopped_at_s or 0.0)
    return 0


COMMANDS = {"control": _control, "sim-robot": _sim_robot, "hil": _hil}


def main(command: str, argv: list[str]) -> int:
    """Runs ``rrc-drake COMMAND ARGV`` (errors are reported by :func:`rrc_drake.cli.main`)."""
    args = _parser(command).parse_args(argv)
    args.command = command
    return COMMANDS[command](args)
