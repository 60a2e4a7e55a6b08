# ea_nav node parameters for the TurtleBot 3 Burger.
# Its OpenCR firmware keeps the last Twist until its heartbeat lapses: the watchdog matters.
# Camera: a RealSense on top (realsense-ros 4.x, align_depth.enable:=true): launch with
#   driver:=realsense (camera/camera/color/image_raw, camera/camera/aligned_depth_to_color/
#   image_raw, camera/camera/color/camera_info; the tables and sources: ea_nav_ros/drivers.py).
# Load with
#   ros2 launch ea_nav ea_nav.launch.py robot:=turtlebot3_burger driver:=realsense
#   ros2 run ea_nav ea_nav_node --ros-args --params-file config/turtlebot3_burger.yaml
# Units: metres, seconds, m/s, rad/s. Values here override the robot profile's defaults.
ea_nav:
  ros__parameters:
    # Robot profile (turtlebot3_burger | turtlebot4 | go2): default body and speed limits.
    robot: turtlebot3_burger
    # Body length along the heading [m] (the paper's L).
    embodiment.length: 0.138
    # Body width across the heading [m] (W).
    embodiment.width: 0.178
    # Body height above the ground [m] (H).
    embodiment.height: 0.192
    # P_max: tallest obstacle the body drives over [m]; must stay below embodiment.height.
    embodiment.max_traversable_height: 0.01
    # Largest forward/backward speed published on cmd_vel [m/s].
    max_linear_speed: 0.22
    # Largest turn rate published on cmd_vel [rad/s].
    max_angular_speed: 2.84
    # Policy ticks per second [Hz]; every tick publishes exactly one command.
    control_rate_hz: 10.0
    # Predicted clearance [m] below which a plan is risky and gets corrected (delta_s).
    risk_threshold: 0.5
    # tau: a correction bin is feasible when its probability exceeds this. Left out, it is
    # the checkpoint's calibrated tau (metadata correction_threshold), else 0.5:
    # correction_threshold: 0.5
    # Apply risk-aware correction to risky plans.
    use_correction: true
    # Torch device: cpu, or cuda where available.
    device: cpu
    # Policy inference path: reference (fp32) or fast (bf16 where native, else int8 on CPU
    # for the paper preset; RGB off the tick).
    inference: reference
    # An input (RGB, depth, odometry) older than this [s] stops the robot.
    sensor_timeout: 0.5
    # Distance to the goal [m] at which the robot stops and reports the goal reached.
    goal_tolerance: 0.2
    # Within this distance of the goal [m] a plan with no predicted risk becomes the arc through
    # the goal (the learned plan under-turns at close range); risky plans keep the gate; 0: off.
    goal_capture_radius: 0.6
    # Verified correction: a bin also needs this predicted clearance [m]; negative: off, the
    # paper's rule (p > tau alone).
    correction_min_clearance: -1.0
    # Forward speed cap near predicted obstacles never drops below this fraction; 1: no cap.
    risk_speed_floor: 1.0
    # Forward speed sent: a risk-free plan's v this many actions ahead (the policy cannot see its
    # own speed, so every plan starts slow); 0: the first action.
    speed_lookahead_steps: 0
    # Check every command against the obstacles seen in depth (needs camera_info).
    depth_guard: true
    # Before driving to a new goal, turn in place once and face the heading the policy drives
    # fastest on (it cannot see a detour behind it); skipped when the start heading scores well.
    start_scan: true
    # Clearance [m] the depth guard keeps between the footprint and what depth saw.
    depth_guard_margin: 0.05
    # Publish geometry_msgs/TwistStamped (Nav2 Jazzy style) instead of Twist on cmd_vel.
    cmd_vel_stamped: false
    # Take RGB from camera/color/image_raw/compressed (jpeg/png) instead of the raw image.
    rgb_compressed: false
    # Largest RGB/depth stamp difference [s] that still pairs two frames.
    sync_slop: 0.05
    # A tick unfinished after watchdog_factor / control_rate_hz [s]: the watchdog stops the robot.
    watchdog_factor: 3.0
    # The checkpoint parameter defaults to the shipped tiny model; set it to use another:
    # checkpoint: /path/to/ea_nav.safetensors
    # A goal [x, y] in metres relative to the start pose (x forward, y left), instead of goal_pose:
    # goal: [2.0, 0.0]
    # --- beside a robot stack (ea_nav_ros/robot_params.py); the defaults, uncomment to change:
    # Read /tf and /tf_static: goals in any frame TF connects (map from SLAM/AMCL, ...), placed
    # again every tick, and the camera mount check against the trained mount.
    # use_tf: true
    # A dynamic TF transform older than this [s] cannot place a goal: the robot stops (WARN).
    # transform_tolerance: 1.0
    # PoseStamped goals (RViz 2D Goal Pose). Nav2's bt_navigator also listens on goal_pose:
    # beside Nav2 set it to '' (off) or remap it, so one click does not drive two stacks.
    # goal_topic: goal_pose
    # nav2_msgs/action/NavigateToPose server; private (/ea_nav/navigate_to_pose), so it never
    # collides with bt_navigator's navigate_to_pose. '' switches it off.
    # action_name: '~/navigate_to_pose'
    # An action goal without progress (stale input, missing TF, blocked) this long [s] aborts.
    # action_abort_timeout: 10.0
