# A post stands just left of the straight line from the robot to the bottle. In the empty
# scene the best grasp comes straight from the front with the forearm low; the post blocks
# it, and the arm comes in from the front-right instead (another couple of the bottle).
target:
  mesh: ../objects/bottle.obj
  xyz: [0.38, 0.0, 0.0]
obstacles:
  - name: post
    cylinder: {radius: 0.02, length: 0.25}
    xyz: [0.24, 0.05, 0.125]
