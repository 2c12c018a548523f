# The anthropomorphic 6-DOF arm (left), the mirror image of the right one with its fixed pinch hand.
name: humanoid_left
model: ../humanoid_arm/humanoid_arm_left.urdf
package_xml: ../package.xml
joints: [shoulder_flexion, shoulder_abduction, shoulder_rotation, elbow_flexion, forearm_rotation, wrist_flexion]
wrist_joint: wrist_flexion
frames:
  shoulder: shoulder_center
  elbow: elbow_center
  wrist: wrist_center
  hand: hand_frame
  pinch: pinch_frame
  body: torso_frame
hand:
  pinch_point: [0.0, 0.0, 0.135]
  closing_axis: [0.0, 1.0, 0.0]
  approach_axis: [0.0, 0.0, 1.0]
  opening: {min: 0.005, max: 0.080}
  pads: [pad_a, pad_b]
# Upper arm down, forearm raised forward and up: the hand above the table, clear of it, and
# the elbow turned toward the human model's elevation for this wrist as far as the torso
# allows at 2 cm (the start of every reaching motion is itself human-like).
home: [0.002, 0.123, -0.036, 2.296, 0.033, 0.005]
side: left
workspace_xy: [0.36, 0.0]
