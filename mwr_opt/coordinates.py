"""The coordinate order used everywhere: q = (y, θ1, θ2, θ3, θ4, θ5) [m, rad]."""

JOINT_NAMES = ("y", "theta1", "theta2", "theta3", "theta4", "theta5")
"""Names of the six coordinates, vehicle first."""

JOINT_UNITS = ("m", "rad", "rad", "rad", "rad", "rad")
"""SI unit of each coordinate."""
