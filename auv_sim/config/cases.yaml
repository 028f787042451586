# AUV scenario cases (reconstruction of the paper's five cases; ../shared/design/model.md).
# Each case: initial course `heading` [rad, from east, CCW], horizontal `speed` [m/s],
# `vertical_speed` [m/s, up positive], and a turn-rate profile `segments`: a list of
# [duration s, turn rate rad/s CCW], repeated cyclically (empty: straight).
# Mean absolute turning rate (MATR) of the noise-free profile, increasing in this order:
#   case1 (0) < case2 < case3 < case5 < case4 (largest). tests/test_auv_cases.py checks it.
case1:
  description: straight line
  heading: 0.0
  speed: 2.0
  vertical_speed: 0.0
  segments: []
case2:
  description: gentle arcs, alternating left and right
  heading: 0.0
  speed: 2.0
  vertical_speed: 0.0
  segments: [[100.0, 0.005], [100.0, -0.005]]
case3:
  description: S-curve between straight legs
  heading: 0.0
  speed: 2.0
  vertical_speed: 0.0
  segments: [[50.0, 0.0], [100.0, 0.015], [100.0, -0.015], [50.0, 0.0]]
case4:
  description: tight repeated turns
  heading: 0.0
  speed: 2.0
  vertical_speed: 0.0
  segments: [[20.0, 0.0], [40.0, 0.05], [20.0, 0.0], [40.0, -0.05]]
case5:
  description: mixed survey legs, a sharp turn, then gentle corrections
  heading: 0.0
  speed: 2.0
  vertical_speed: 0.0
  segments: [[60.0, 0.0], [40.0, 0.04], [60.0, 0.0], [60.0, -0.02], [80.0, 0.01]]
