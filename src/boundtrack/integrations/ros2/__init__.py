"""boundtrack on ROS 2 without a ROS installation: Cyclone DDS speaking ROS 2's wire format (extra ``ros2``).

* :mod:`~boundtrack.integrations.ros2.msgs`: the ROS 2 messages used (``nav_msgs/Odometry``, ``nav_msgs/Path``,
  ``geometry_msgs/Twist``, ...) as Cyclone IDL structs with the DDS type names of ``rmw_cyclonedds_cpp``.
* :mod:`~boundtrack.integrations.ros2.dds`: topics ``rt/<name>``, ROS 2's default QoS, the loopback config.
* :mod:`~boundtrack.integrations.ros2.plan`: a ``nav_msgs/Path`` as a reference (timed or geometric).
* :mod:`~boundtrack.integrations.ros2.node`: :class:`TrackingNode`, ``boundtrack ros2 node``.
* :mod:`~boundtrack.integrations.ros2.sim`: :class:`SimRobot`, ``boundtrack ros2 sim``.

Importing this package (and ``plan``) needs nothing; the other modules need ``cyclonedds``
(``pip install 'boundtrack[ros2]'``) and raise a one-line ``ImportError`` saying so without it. See docs/ros2.md.
"""
