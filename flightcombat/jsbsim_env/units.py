"""Unit conversions, used at the JSBSim boundary only (JSBSim speaks feet, knots, slugs).

Everything past :mod:`flightcombat.jsbsim_env.simulator` is in SI units and radians.
"""

import math

#: International foot, exactly (NIST).
FT_TO_M = 0.3048
M_TO_FT = 1.0 / FT_TO_M
#: International knot, exactly: 1852 m per hour.
KT_TO_MPS = 1852.0 / 3600.0
MPS_TO_KT = 1.0 / KT_TO_MPS
DEG_TO_RAD = math.pi / 180.0
RAD_TO_DEG = 180.0 / math.pi
#: Standard gravity (m/s^2), the reference of load factor figures.
STANDARD_GRAVITY_MPS2 = 9.80665
