"""The application core: what an optimisation, a footprint, a sweep row and a verification are.

Pure and typed: imports the engine and the optimiser, never the service, a web framework or a
database package.
"""
