# KinTeach default scene: the thesis's cell. The robot stands in the middle of a 1 x 1 m table
# (10 cm thick: thin geoms let fast links pass through in simulation) with a parallel gripper.
schema_version: 1
name: Default cell (1 x 1 m table, gripper)
robot_base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
table: {size: [1.0, 1.0], thickness: 0.1, center: [0, 0], top: 0.0}
tool:
  name: parallel gripper
  tcp: {xyz: [0, 0, 0.15], rpy: [0, 0, 0]}
  shapes:
    - {name: gripper_body, type: cylinder, radius: 0.04, length: 0.08, xyz: [0, 0, 0.045]}
    - {name: gripper_fingers, type: box, size: [0.09, 0.025, 0.06], xyz: [0, 0, 0.115]}
obstacles: []
