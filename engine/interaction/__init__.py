"""Full-interaction verification model (issue 6): time-marching multi-rotor lifting line with a
vortex-lattice wake, acoustics from its loads, trim with interaction and ``verify``."""
