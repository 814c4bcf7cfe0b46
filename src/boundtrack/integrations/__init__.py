"""Adapters that run boundtrack's controllers inside other tools; each needs its own optional extra.

``boundtrack.integrations.irsim``: the constrained tracker as an ir-sim diff-drive robot's controller
(``pip install 'boundtrack[irsim]'``).

``boundtrack.integrations.ros2``: any controller as a live ROS 2 node on Cyclone DDS, in ROS 2's wire format,
and a simulated robot for it (``pip install 'boundtrack[ros2]'``; ``boundtrack ros2 node``).
"""
