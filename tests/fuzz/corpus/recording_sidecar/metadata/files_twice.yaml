rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: {kinteach.robot: ur5}
  duration: {nanoseconds: 312000000}
  files:
  - duration: {nanoseconds: 312000000}
    message_count: 40
    path: rec.db3
    starting_time: {nanoseconds_since_epoch: 0}
  message_count: 40
  relative_file_paths: [rec.db3, rec.db3]
  ros_distro: rosbags
  starting_time: {nanoseconds_since_epoch: 0}
  storage_identifier: sqlite3
  topics_with_message_count:
  - message_count: 40
    topic_metadata:
      name: /joint_states
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: ''
  version: 9
