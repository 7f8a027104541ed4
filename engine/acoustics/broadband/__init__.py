"""Broadband airfoil self-noise (Brooks, Pope & Marcolini 1989) and one-third-octave bands."""
