# A box between the robot and the bottle, 20 cm in front of it: the forearm rises over the
# box with the elbow raised to the side, and the hand comes in level.
target:
  mesh: ../objects/bottle.obj
  xyz: [0.38, 0.0, 0.0]
obstacles:
  - name: box
    box: [0.06, 0.10, 0.10]
    xyz: [0.15, 0.0, 0.05]
