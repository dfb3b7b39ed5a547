"""The closed-loop Diagram builders: the parts both configurations use (loop_parts.py), θ(0)
(initial_pose.py), the modular (modular_loop.py), fused (fused_loop.py) and baseline (baseline_loop.py)
loops, and the entry :func:`~rrc_drake.diagrams.closed_loop.MakeClosedLoop`. Builders build; they do not run a
simulation or refuse input beyond the sizes they need.

May import: rrc_drake.scenario, rrc_drake.plant, rrc_drake.systems and everything below them.
"""
