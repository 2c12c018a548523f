# The bottle inside a closed box of walls with a lid: no grasp is possible, and the plan says
# why for every candidate.
target:
  mesh: ../objects/bottle.obj
  xyz: [0.38, 0.0, 0.0]
obstacles:
  - {name: front, box: [0.01, 0.20, 0.22], xyz: [0.31, 0.0, 0.11]}
  - {name: back, box: [0.01, 0.20, 0.22], xyz: [0.45, 0.0, 0.11]}
  - {name: left, box: [0.15, 0.01, 0.22], xyz: [0.38, 0.10, 0.11]}
  - {name: right, box: [0.15, 0.01, 0.22], xyz: [0.38, -0.10, 0.11]}
  - {name: lid, box: [0.15, 0.21, 0.01], xyz: [0.38, 0.0, 0.225]}
