rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ea_nav.camera_rate_hz: '15'
    ea_nav.embodiment_m: 0.3420 0.3390 0.3510 0.0150
    ea_nav.generator: ea_nav_ros.recorder
    ea_nav.odom_rate_hz: '20'
    ea_nav.robot: turtlebot4
    ea_nav.seed: '0'
    ea_nav.start_after_s: '5'
    ea_nav.world: gap
  duration:
    nanoseconds: 8000000000
  files:
  - duration:
      nanoseconds: 8000000000
    message_count: 606
    path: sim_turtlebot4_gap.mcap
    starting_time:
      nanoseconds_since_epoch: 1750000005000000000
  message_count: 606
  relative_file_paths:
  - sim_turtlebot4_gap.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1750000005000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1
    topic_metadata:
      name: goal_pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 81
    topic_metadata:
      name: cmd_vel
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/Twist
      type_description_hash: 
        RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a
  - message_count: 121
    topic_metadata:
      name: camera/color/image_raw
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: 
        RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 121
    topic_metadata:
      name: camera/depth/image_rect_raw
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: 
        RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 121
    topic_metadata:
      name: camera/color/camera_info
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CameraInfo
      type_description_hash: 
        RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275
  - message_count: 161
    topic_metadata:
      name: odom
      offered_qos_profiles: []
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  version: 9
