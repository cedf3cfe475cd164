rosbag2_bagfile_information:
  version: 8
  storage_identifier: mcap
  duration:
    nanoseconds: 8000000000
  starting_time:
    nanoseconds_since_epoch: 1765000000000000000
  message_count: 497
  topics_with_message_count:
  - topic_metadata:
      name: /joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles: ''
      type_description_hash: ''
    message_count: 400
  - topic_metadata:
      name: /tf_static
      type: tf2_msgs/msg/TFMessage
      serialization_format: cdr
      offered_qos_profiles: ''
      type_description_hash: ''
    message_count: 1
  - topic_metadata:
      name: /tf
      type: tf2_msgs/msg/TFMessage
      serialization_format: cdr
      offered_qos_profiles: ''
      type_description_hash: ''
    message_count: 80
  - topic_metadata:
      name: /camera/camera/aligned_depth_to_color/camera_info
      type: sensor_msgs/msg/CameraInfo
      serialization_format: cdr
      offered_qos_profiles: ''
      type_description_hash: ''
    message_count: 8
  - topic_metadata:
      name: /camera/camera/aligned_depth_to_color/image_raw/compressedDepth
      type: sensor_msgs/msg/CompressedImage
      serialization_format: cdr
      offered_qos_profiles: ''
      type_description_hash: ''
    message_count: 8
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - rosbag2_2026_12_14-10_00_00_0.mcap
  - rosbag2_2026_12_14-10_00_00_1.mcap
  files:
  - path: rosbag2_2026_12_14-10_00_00_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1765000000000000000
    duration:
      nanoseconds: 0
    message_count: 163
  - path: rosbag2_2026_12_14-10_00_00_1.mcap
    starting_time:
      nanoseconds_since_epoch: 1765000000000000000
    duration:
      nanoseconds: 0
    message_count: 334
  custom_data: {}
  ros_distro: jazzy
