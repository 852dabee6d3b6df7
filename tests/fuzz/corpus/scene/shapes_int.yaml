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
tool: {name: g, shapes: 5}
obstacles:
- name: bin
  type: box
  size: [0.2, 0.2, 0.1]
  xyz: [0.45, 0.3, 0.05]
