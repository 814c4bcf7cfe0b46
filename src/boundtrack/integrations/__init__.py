"""Adapters that run boundtrack's controllers inside other tools; each needs its own optional extra.

``boundtrack.integrations.irsim``: the constrained tracker as an ir-sim diff-drive robot's controller
(``pip install 'boundtrack[irsim]'``).
"""
