# A parallel gripper held open at 85 mm, with pads at the fingertips only. Only the pads are
# named: the pinch point, the closing and approach axes and the opening are derived from
# them (midway between the pad faces; check-robot prints what it derived).
name: parallel_gripper
model: parallel_gripper.urdf
frames:
  hand: parallel_gripper
hand:
  pads: [left_pad, right_pad]
