schema_version: 1
name: fuzz cell
robot_base:
  xyz: [0, 0, 0]
  rpy: [0, 0, 0]
table:
  size: [1.0, 1.0]
  thickness: 0.1
  center: [0, 0]
  top: 0.0
tool:
  name: gripper
  tcp:
    xyz: [0, 0, 0.15]
    rpy: [0, 0, 0]
  shapes:
  - name: body
    type: cylinder
    radius: 0.04
    length: 0.08
    xyz: [0, 0, 0.045]
obstacles:
- name: c
  type: cone
  xyz: [0.5, 0, 0]
