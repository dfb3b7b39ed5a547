"""Figures and animations of runs: the paper's planar figures, the spatial task's figures, the writers that
pick them per scenario, and the Meshcat animations.

May import: rrc_drake.checks, rrc_drake.simulation and everything below them. Never the hardware path or
a job.
"""
