"""Numerics at the bottom of boundtrack: angles, parameters, references, the control law and the plants.

Nothing in this package does I/O, prints or plots (an import-linter contract enforces it).
"""
