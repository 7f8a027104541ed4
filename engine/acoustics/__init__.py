"""Compact Ffowcs Williams-Hawkings acoustics with exact harmonic phase superposition."""
