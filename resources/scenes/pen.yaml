# A pen on the flange for writing on the table (the TCP is the pen's tip).
schema_version: 1
name: Pen on a 1 x 1 m table
table: {size: [1.0, 1.0], thickness: 0.1, center: [0, 0], top: 0.0}
tool:
  name: pen
  tcp: {xyz: [0, 0, 0.14]}
  shapes:
    - {name: pen, type: cylinder, radius: 0.008, length: 0.12, xyz: [0, 0, 0.07]}
    - {name: tip, type: sphere, radius: 0.004, xyz: [0, 0, 0.136]}
# The pen's tip writes on the table: the one contact a motion that presses may make.
contact: {tool: tip, surface: table}
