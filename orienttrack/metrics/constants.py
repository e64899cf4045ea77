"""Constants of the metrics: clipping density, uniform density, AUC ranges, the paper's multiples."""

import math

#: Lowest density the paper's log-likelihood metric admits (values below are clipped).
CLIP_DENSITY = 1e-6
#: Uniform density on rotations w.r.t. the volume-``pi**2`` measure (the paper's 0.101).
UNIFORM_DENSITY = 1.0 / math.pi**2
#: ``log(1/pi**2) = -2.2895`` (the paper's -2.29).
LOG_UNIFORM_DENSITY = -math.log(math.pi**2)
#: Largest ADD / ADD-S threshold of the AUC, metres (PoseCNN).
ADD_MAX_THRESHOLD = 0.1
#: Largest rotation-angle threshold of the angular AUC, radians (180 degrees).
ANGLE_MAX_THRESHOLD = math.pi
#: Threshold multiples of the uniform density used in the paper's Table III (union of its rows).
PAPER_THRESHOLD_MULTIPLES = (None, 1.0, 2.0, 5.0, 10.0, 15.0, 50.0, 100.0, 200.0, 250.0, 1e3, 2e3)
