"""Full-interaction verification model: time-marching multi-rotor lifting line with a
vortex-lattice wake, acoustics from its loads, trim with interaction and ``verify``.

See docs/interaction.md. Entry points: :func:`engine.interaction.verify.verify`,
:class:`engine.interaction.settings.InteractionSettings`,
:func:`engine.interaction.simulation.simulate` and the resumable
:class:`engine.interaction.simulation.Simulation`.
"""
