"""Physical constants shared by the engine (SI)."""

#: Standard gravity [m/s^2] (ISO 2533 / CGPM 1901).
G_M_S2 = 9.80665
