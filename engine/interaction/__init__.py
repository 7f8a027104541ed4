"""Full-interaction verification model (issue 6): time-marching multi-rotor lifting line with a
vortex-lattice wake, acoustics from its loads, trim with interaction and ``verify``.

See docs/interaction.md. Entry points: :func:`engine.interaction.liftingline.simulate`,
:class:`engine.interaction.liftingline.Simulation`, :func:`engine.interaction.verify.verify`.
"""
