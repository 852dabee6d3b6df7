# A wiper on the flange (the TCP is the bottom of its sponge) and a plate on springs to wipe.
schema_version: 1
name: Wiper over a sprung plate
table: {size: [1.0, 1.0], thickness: 0.1, center: [0, 0], top: 0.0}
tool:
  name: wiper
  tcp: {xyz: [0, 0, 0.16]}
  shapes:
    - {name: holder, type: cylinder, radius: 0.012, length: 0.12, xyz: [0, 0, 0.06]}
    - {name: sponge, type: sphere, radius: 0.02, xyz: [0, 0, 0.14]}
obstacles:
  # On springs on a stand 60 mm above the table (a compliant motion keeps its 50 mm tube clear of the table):
  # 2 N per mm pushed down, at most 25 mm.
  - name: plate
    type: box
    size: [0.3, 0.2, 0.02]
    xyz: [0.38, 0.1, 0.07]
    spring: {stiffness: 2000, damping: 40, travel: 0.025}
# The sponge wipes the plate: the one contact a motion that presses may make.
contact: {tool: sponge, surface: plate}
