format: kinteach-recording
format_version: 1
robot: ur5
joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
rate_hz: .nan
scene: ''
notes: ''
started: ''
