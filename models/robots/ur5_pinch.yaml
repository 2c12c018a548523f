# The UR5 of the example-robot-data package (pip install example-robot-data, or the dev
# extra) with drake-grasp's pinch hand on its tool flange: neither file is edited. The arm's
# own weld to the world is replaced by base_pose (at the table's near edge).
name: ur5_pinch
model: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
packages:
  example-robot-data: {distribution: example-robot-data, path: cmeel.prefix/share/example-robot-data}
srdf: package://example-robot-data/robots/ur_description/srdf/ur5.srdf
base_link: base_link
base_pose: {xyz: [-0.10, 0.0, 0.0]}
joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
gripper: {hand: pinch, parent: tool0}
home: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
side: right
