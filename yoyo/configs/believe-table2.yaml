# The robot believes TABLE II's yo-yo whatever the true one is (yoyo.*): the belief is pinned, so
# --set yoyo.m=0.06 changes the truth only. The string length l is what a ruler gives: the robot
# knows it (model.params.l is left to follow yoyo.l). With the default drop self-calibration the
# belief is only the calibration's starting point and its fallback when a fit is refused.
#   yoyo run --config yoyo/configs/believe-table2.yaml --set yoyo.m=0.06
model:
  params:
    m: 0.052        # kg
    r: 0.01         # m
    l_w: 0.001      # m
    J: 6.0e-5       # kg m^2
    e: 6.5e-4       # N s/rad
