# Parameters of boundtrack's ROS 2 node, in Nav2's form:  boundtrack ros2 node --params boundtrack.yaml
# Every value here is the default. sample_time, limits and controller are the run specification's
# (docs/spec.md: the same names, kinds and checks as a scenario file's [controller] and [limits]);
# the rest belong to the node (docs/ros2.md). ROS 2's dotted names work too: "limits.v_max: 0.5".
boundtrack:
  ros__parameters:
    sample_time: 0.1              # T0, s: one /cmd_vel every T0 (the paper's)
    odom_timeout: 0.5             # s: odometry older than this (since it arrived) -> zero command
    cmd_vel_stamped: false        # true: geometry_msgs/msg/TwistStamped (Nav2 on Jazzy), else Twist
    frame_id: odom                # the frame of /odom's pose and of every /plan (no tf here)
    base_frame_id: base_link      # the frame of a TwistStamped command
    corners: blend                # a plan without stamps: corners blended (or stop: stop and turn in place)
    corner_tolerance: 0.05        # m: ... within this of its poses (docs/paths.md)
    odom_topic: /odom             # nav_msgs/msg/Odometry in
    plan_topic: /plan             # nav_msgs/msg/Path in (Nav2's planner topic)
    cmd_vel_topic: /cmd_vel       # geometry_msgs/msg/Twist (or TwistStamped) out
    reference_topic: /boundtrack/reference  # geometry_msgs/msg/PoseStamped out: the point tracked
    status_topic: /boundtrack/status        # std_msgs/msg/String out: one JSON object per command
    node_name: boundtrack         # the node's name in the ROS 2 node graph (ros2 node list)
    ros_distro: auto              # the robot's ROS 2 distribution (humble, jazzy, ...); auto: $ROS_DISTRO, else jazzy
    limits:
      v_max: 0.5                  # |V| bound, m/s (Eqs. 23-25)
      w_max: 0.45                 # |W| bound, rad/s
      # a_max: 0.5                # robot limits, held inside the controller's NLP (docs/limits.md):
      # alpha_max: 1.5            #   |dV/dt| m/s^2, |dW/dt| rad/s^2,
      # wheel_speed_max: 0.6      #   wheel speeds |V +- W track_width/2| m/s
      # track_width: 0.33         #   m
    controller:
      kind: constrained           # the paper's controller; also fixed, kanayama, mpc, pure-pursuit
      # preset: tuned             # the latest comparison's tuned settings (docs/spec.md); or paper
      kv_min: 0.92                # the gain intervals of Eqs. 23-24
      kw_min: 0.94
      kv_max: 1.0
      kw_max: 1.0
      method: exact
      heading_lookahead: predict
      keep_curvature: false
      speed_law: paper
      direction: forward
      observer: 0.0
      plan: 0.0                   # s: the floor planning's window (docs/plan.md); 0: off
      # preview: 0.8              # corner preview, turns at preview * w_max (off by default)
      goal_tolerance: 0.05        # m: at the plan's end, at rest within this (status arrived) ...
      restart_tolerance: 0.15     # m: ... until pushed beyond this
      goal_heading: false         # true: then turn in place to the plan's last heading
      heading_tolerance: 0.05     # rad
