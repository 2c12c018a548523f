# The pinch hand on its own (the arms' hand): mount it on an arm with a robot file's
# gripper key, e.g. gripper: {hand: pinch, parent: tool0}. Its origin is the centre of the
# mounting face, z along the fingers, y the closing axis.
name: pinch
model: pinch_hand.urdf
frames:
  hand: pinch_hand
  pinch: pinch_frame
hand:
  pinch_point: [0.0, 0.0, 0.115]      # 55 mm from the palm, 10 mm from the fingertips
  closing_axis: [0.0, 1.0, 0.0]
  approach_axis: [0.0, 0.0, 1.0]
  opening: {min: 0.005, max: 0.080}
  pads: [pad_a, pad_b]                # each covers its finger's inner face to the tip
