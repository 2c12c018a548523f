# A bottle on the lower board of an open shelf: boards above and below, a back wall and two
# side walls. The hand must come in from the front between the boards.
target:
  mesh: ../objects/bottle.obj
  xyz: [0.40, 0.0, 0.08]
obstacles:
  - {name: lower_board, box: [0.26, 0.50, 0.02], xyz: [0.42, 0.0, 0.07]}
  - {name: upper_board, box: [0.26, 0.50, 0.02], xyz: [0.42, 0.0, 0.30]}
  - {name: back_wall, box: [0.02, 0.50, 0.25], xyz: [0.56, 0.0, 0.185]}
  - {name: left_wall, box: [0.26, 0.02, 0.25], xyz: [0.42, 0.26, 0.185]}
  - {name: right_wall, box: [0.26, 0.02, 0.25], xyz: [0.42, -0.26, 0.185]}
  - {name: left_leg, box: [0.02, 0.02, 0.06], xyz: [0.30, 0.24, 0.03]}
  - {name: right_leg, box: [0.02, 0.02, 0.06], xyz: [0.30, -0.24, 0.03]}
