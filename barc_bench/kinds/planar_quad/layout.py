"""The planar quadrotor's curriculum state layout and BRS subsystems, defined once: the kind, its simulator,
task logic, curriculum model and end-of-episode geometry all read them from here."""

STATE = ("x", "vx", "y", "vy", "phi", "omega")
"""Curriculum state columns: position (m) and velocity (m/s) in the vertical plane, roll (rad), roll rate
(rad/s)."""
SUBSYSTEMS = ("vx_phi", "vy_phi", "x", "y", "omega")
"""The BRS subsystems of the curriculum model: keys of ``[curriculum.grid]``."""
X, VX, Y, VY, PHI, OMEGA = range(len(STATE))
