"""The `ssrms-5m` arm, shared by the Python baselines.

Each joint: a fixed origin offset (translation only) from the previous joint
frame, then a revolute joint about one axis of that frame; then a fixed tool
offset.  All zero = stretched along +x.  Limits are +-180 deg on every joint.
"""

import numpy as np

# (origin offset xyz, axis index 0=x 1=y 2=z)
JOINTS = [
    ((0.0, 0.0, 0.0), 0),
    ((0.0, 0.0, 0.5), 2),
    ((0.0, -0.5, 0.0), 1),
    ((5.0, 0.0, 0.0), 1),
    ((5.0, 0.0, 0.0), 1),
    ((0.0, -0.5, 0.0), 2),
    ((0.0, 0.0, -0.5), 0),
]
TOOL = (0.6, 0.0, 0.0)
DOF = len(JOINTS)
LIMIT = np.pi  # +-180 deg on every joint

# Five fixed configurations (degrees) used for the cross-checks.
CHECK_CONFIGS_DEG = [
    [0, 0, 0, 0, 0, 0, 0],
    [10, 20, 30, 40, 50, 60, 70],
    [-45, 90, -30, 120, -60, 15, 170],
    [179, -179, 1, -90, 90, -1, 45],
    [33.3, -12.5, 77.7, -150.2, 20.1, 99.9, -65.4],
]
