"""The car's curriculum state layout and BRS subsystems, defined once: the kind, its simulator, task logic and
curriculum model all read them from here."""

STATE = ("x", "y", "theta", "v", "kappa")
"""Curriculum state columns: position (m), heading (rad), speed (m/s), curvature (1/m)."""
SUBSYSTEMS = ("x_theta", "y_theta", "v", "kappa")
"""The BRS subsystems of the curriculum model: keys of ``[curriculum.grid]``."""
X, Y, THETA, V, KAPPA = range(len(STATE))
