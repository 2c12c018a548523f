# The box among other things on the table: a can, an orange, and a mug (a mesh obstacle,
# non-convex, split into convex pieces).
robot:
  name: humanoid_right
  home: [0.0, 0.2, 0.0, 2.3, 0.0, 0.0]
target:
  mesh: ../objects/box.obj
  xyz: [0.36, 0.0, 0.0]
  rpy_deg: [0, 0, 20]
obstacles:
  - name: can
    cylinder: {radius: 0.033, length: 0.12}
    xyz: [0.42, 0.13, 0.06]
  - name: orange
    sphere: {radius: 0.04}
    xyz: [0.48, -0.06, 0.04]
  - name: mug
    mesh: ../objects/mug.obj
    xyz: [0.30, -0.17, 0.0]
    rpy_deg: [0, 0, 90]
