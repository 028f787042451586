"""The AUV state layout, named once: x_u = [x, y, z, vx, vy, vz] in the `enu` frame.

Every module indexes the state through these names, never through bare numbers.
"""

STATE_DIM = 6
POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
X, Y, Z, VX, VY, VZ = range(STATE_DIM)
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz")
