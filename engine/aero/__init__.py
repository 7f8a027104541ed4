"""Rotor aerodynamics (blade-element momentum theory, polars) and vehicle trim."""
