"""Phase optimiser: surrogate-based optimisation, real-coded GA and a direct reference search.

It knows nothing about acoustics: it minimises any function of periodic variables.
"""
