"""Planar multibody dynamics core (Numba). Imports neither plotting nor the CLI."""
