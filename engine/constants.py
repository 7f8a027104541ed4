"""Physical constants shared by the engine (SI units)."""

#: Standard gravity [m/s^2] (ISO 2533).
G_M_S2 = 9.80665
#: Specific gas constant of dry air [J/(kg K)] (ISO 2533).
R_AIR_J_KG_K = 287.05287
#: Ratio of specific heats of air [-].
GAMMA_AIR = 1.4
#: ISA sea-level temperature [K] and pressure [Pa] (ISO 2533; also the reference pressure of
#: the ISO 9613-1 absorption formula).
T0_K = 288.15
P0_PA = 101325.0
#: Sutherland's law for the dynamic viscosity of air, mu = C T^1.5 / (T + S) [Pa s].
SUTHERLAND_C = 1.458e-6
SUTHERLAND_S_K = 110.4
