"""ea_nav's ROS 2 layer: the rclpy node, the simulator bridge, bag replay and CDR conversion.

Importing this package does not import rclpy; its modules do. One module per role:

The navigation node (``ea_nav_node``)
    ``node``          ``EANavNode``: wiring, parameters, the control tick, outputs, ``main``
    ``input_callbacks``     its sensor and goal_pose callbacks (a mixin)
    ``watchdog_callbacks``  its wall-time watchdog timer and cmd_vel peer check (a mixin)
    ``robot_wiring``        its TF buffer, mount check and action server (a mixin)
    ``diagnostics``         its ~1 Hz aggregated status, sent at once on a change, input
                            rates (a mixin and the pure throttle and rates)
    ``lifecycle_node``      ``EANavLifecycleNode`` (``ea_nav_lifecycle_node``): the same node,
                            managed (configure, activate, deactivate, cleanup, shutdown)
    ``params``        parameter declarations, descriptors, run-time validation
    ``startup``       loading the policy from the checkpoint (``StartupError``)
    ``inputs``        what arrived when, malformed messages, clock jumps
    ``sync``          RGB/depth pairing by header stamps
    ``goal``          the goal in odom, re-expressed in the base frame
    ``decision``      the tick's command from ``ea_nav_core.control``
    ``outputs``       cmd_vel, ~/plan, ~/markers, /diagnostics (``msg_adapters.builders``)
    ``watchdog``      the tick deadline (wall time) and the node-clock stall
    ``input_checks``  decoded but unusable inputs: no valid depth, future stamps, frozen or
                      mismatched pairs, odometry jumps, the largest frame and goal
    ``decoding``      image decoding off the executor, newest message per topic
    ``shutdown``      SIGINT/SIGTERM answered in every phase, even if inherited ignored
    ``robot_params``  TF, goal topic and action parameters
    ``tf``, ``tf_tree``  /tf and /tf_static into a transform tree, the camera mount check
    ``navigate_action``  the nav2_msgs/action/NavigateToPose server
    ``drivers``       remap tables per robot driver (the launch file's)
The Go2 stop relay (``ea_nav_go2_relay``)
    ``go2_relay``     zero cmd_vel -> the Go2 drivers' StopMove
The simulated robot (``ea_nav_sim_bridge``)
    ``sim_bridge``    the bridge node; ``sim_bridge_params`` its parameters
    ``sim_rig``       one simulated robot on an exact sensor schedule (no rclpy)
Recordings and tools
    ``replay``        ``ea-nav-replay``: a bag through the node, outputs to a bag, goldens
    ``recorder``      simulated episodes as bags
    ``demo``          ``ea-nav-demo``: bridge + node over DDS, a small and a large body;
                      ``demo_plot`` its top-down figure
    ``cdr``           rclpy <-> rosbags messages through CDR bytes
Shared plumbing
    ``qos``           QoS profiles and quiet (handler-free) publisher/subscription arguments
    ``sim_time``      use_sim_time without rclpy's busy /clock subscription
    ``spinning``      spinning, stopping timers, shutting executors down, waiting

Topic, frame and node names come from ``msg_adapters.topics``; frame maths from
``ea_nav_core.frames``.
"""
