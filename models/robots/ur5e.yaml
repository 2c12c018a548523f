# A UR5e-like industrial arm (published DH parameters) with the pinch hand as a parallel
# gripper, on a pedestal at the table's near edge. The human model's body frame is at the
# shoulder: x to the robot's right, y forward (toward the table), z up.
name: ur5e
model: ../ur5e/ur5e_pinch.urdf
package_xml: ../package.xml
joints: [shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3]
# theta_6 is the sixth joint, as in the paper's numbering: the tool's roll.
wrist_joint: wrist_3
frames:
  shoulder: shoulder_center
  elbow: elbow_center
  wrist: wrist_center
  hand: hand_frame
  pinch: pinch_frame
  body: body_frame
hand:
  pinch_point: [0.0, 0.0, 0.135]
  closing_axis: [0.0, 1.0, 0.0]
  approach_axis: [0.0, 0.0, 1.0]
  opening: {min: 0.005, max: 0.080}
  pads: [pad_a, pad_b]
# Facing the table (pan half a turn), upper arm up, forearm forward, tool down.
home: [3.14159, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
side: right
workspace_xy: [0.45, 0.0]
