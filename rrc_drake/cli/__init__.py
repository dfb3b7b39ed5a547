"""The command line: ``rrc-drake reproduce | simulate | pose | bench | sweep | control | sim-robot | hil``.
Front-ends parse the options and dispatch to a job (:mod:`rrc_drake.reproduce`, :mod:`rrc_drake.bench`,
:mod:`rrc_drake.sweep`, :mod:`rrc_drake.hardware`); the exit codes and one-line messages are
:mod:`rrc_drake.console`'s.

May import: everything. Nothing imports it.
"""

from rrc_drake.cli.main import main

__all__ = ["main"]
