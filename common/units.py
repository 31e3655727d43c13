"""Physical constants and the conversions of JSBSim's and the datasheets' units into SI.

Written once: every module that needs g, a foot or a knot takes it from here.
"""

from __future__ import annotations

G_MPS2 = 9.80665
"""Standard gravity (also the kilogram-force of APC's tables and the mG of MAVLink)."""

RHO_SEA_LEVEL_KGPM3 = 1.225
"""ISA sea-level density (APC computes its PER3 tables there)."""

M_PER_FT = 0.3048
N_PER_LBF = 4.4482216152605
MPS_PER_KT = 0.514444
PA_PER_PSF = 47.88025898
"""Pressure: pascal per pound-force per square foot (JSBSim's dynamic pressure)."""
PA_PER_HPA = 100.0
KGPM3_PER_SLUGPFT3 = 515.378818
"""Density: kg/m^3 per slug/ft^3."""
