# A rig built differently from the drawing, for the worked example of calibrate (docs/rig.md):
# the crank radius 5 % long, the upper guide 2 % long, the intermediate arm 3 % short, and the
# encoder's zero 0.3 rad from the paper's phi = 0. rig_sim --params-file examples/as_built.yaml
# records such a rig; calibrate finds these values again from the recording alone.
kinematics:
  ros__parameters:
    geometry:
      l_oa: 0.0021
      l_lq: 0.2907
      l_kf: 0.087688
    crank:
      angle_offset: 0.3
