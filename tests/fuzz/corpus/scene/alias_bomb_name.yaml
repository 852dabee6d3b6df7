schema_version: 1
name: [&a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol], &a1 [*a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0], &a2 [*a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1], &a3 [*a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2], &a4 [*a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3], &a5 [*a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4], &a6 [*a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5], &a7 [*a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6], &a8 [*a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7]]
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
- name: bin
  type: box
  size: [0.2, 0.2, 0.1]
  xyz: [0.45, 0.3, 0.05]
