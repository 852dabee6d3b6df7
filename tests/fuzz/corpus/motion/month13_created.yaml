schema_version: 1
kind: kinteach-motion
name: fuzz base
version: 1
parent_version: null
formulation: joint
robot: ur5
joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
parameters: {K: 100.0, D: 20.0, n_bases: 5, dt: 0.02, width: 1.0, alpha_x: 4.605170185988092, regularization: 1.0e-08}
weights:
- [0.0, 0.0, 0.0, 0.0, 0.0]
- [0.0, 0.0, 0.0, 0.0, 0.0]
- [0.0, 0.0, 0.0, 0.0, 0.0]
- [0.0, 0.0, 0.0, 0.0, 0.0]
- [0.0, 0.0, 0.0, 0.0, 0.0]
- [0.0, 0.0, 0.0, 0.0, 0.0]
start: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
goal: [0.2, -1.3708, 1.7708, -1.3708, -1.3708, 0.2]
duration: 1.0
source: {path: '', sha256: ''}
created: 2020-13-45
notes: ''
