"""From simulation to the robot: the controller and a simulated robot on Drake's LCM Panda protocol.

- :mod:`~rrc_drake.scenario.hardware`: the scenario's ``hardware`` section.
- :mod:`~rrc_drake.hardware.controller_side`: ``rrc-drake control``, the controller alone.
- :mod:`~rrc_drake.hardware.robot_side`: ``rrc-drake sim-robot``, the simulated robot driver.
- :mod:`~rrc_drake.hardware.safety`: the safety stops.
- :mod:`~rrc_drake.hardware.force`: the F/T sensor on both sides.
- :mod:`~rrc_drake.hardware.hil`: both on one LCM bus, and the real-time runner.

May import: rrc_drake.checks, rrc_drake.simulation, rrc_drake.diagrams and everything below them;
never figures or a job. Its command line is :mod:`rrc_drake.cli.hardware`.
"""
