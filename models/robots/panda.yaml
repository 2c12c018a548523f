# The Franka Emika Panda with its own hand, as the example-robot-data package ships it
# (pip install example-robot-data, or the dev extra): no file of the vendor's is edited.
# The fingers are held open at 40 mm each, the pads are the fingers' links (their rubber
# tips are found as the geometries facing each other), and the shoulder, elbow and wrist
# centres, the pinch point and the axes are derived from the model (check-robot shows them).
name: panda
model: package://example-robot-data/robots/panda_description/urdf/panda.urdf
packages:
  example-robot-data: {distribution: example-robot-data, path: cmeel.prefix/share/example-robot-data}
srdf: package://example-robot-data/robots/panda_description/srdf/panda.srdf
base_link: panda_link0
base_pose: {xyz: [-0.20, 0.0, 0.0]}
joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
wrist_joint: panda_joint7
fixed_joints: {panda_finger_joint1: 0.04, panda_finger_joint2: 0.04}
frames:
  hand: panda_hand
hand:
  pads: {left: panda_leftfinger, right: panda_rightfinger}
# The vendor's ready posture (its SRDF's default): the hand above the table.
home: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
side: right
