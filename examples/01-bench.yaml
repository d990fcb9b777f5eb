# The switchgear paper's test bench (sec. V): two straight runs joined by a 90 deg
# corner, four clamps. The paper has 46 cm from the start to the first clamp; here it
# is 42 cm, so that clamp 1 lies 8 cm before the corner peg: the Fix lowers the cable
# in 30 mm past the clamp, its fingers reaching 15 mm on either side, and needs 54 mm
# to the peg, which the track's box (y <= 0.50 m) has no room for after 46 cm. The
# second clamp sits right after the corner peg, so the corner and it become one
# CornerFix.
kind: path
id: BENCH-01
cell: panda-switchgear
cable: {diameter_mm: 4.0, length_m: 1.2}
tension_N: 3.0
points:
  - {label: start,  xyz: [0.32, 0.00, 0.06]}
  - {label: fix,    xyz: [0.32, 0.42, 0.06]}
  - {label: corner, xyz: [0.32, 0.50, 0.06]}
  - {label: fix,    xyz: [0.24, 0.50, 0.06]}
  - {label: fix,    xyz: [0.14, 0.50, 0.06]}
  - {label: fix,    xyz: [0.04, 0.50, 0.06]}
  - {label: end,    xyz: [0.00, 0.50, 0.06]}
