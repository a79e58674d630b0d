# The user's own yo-yo: the TRUE yo-yo (yoyo.*) drawn over the yo-yos people play, while the robot
# believes TABLE II (model.params pinned by the base; the string length is known, as a ruler
# gives it). This varies the truth, not the belief; the robot's drop self-calibration (the default)
# has to find the yo-yo it was never told about. 200 Latin-hypercube draws, 60 s each.
#   yoyo campaign run new-yoyo --out runs/new-yoyo
#   yoyo campaign report runs/new-yoyo --out runs/new-yoyo/report
name: new-yoyo
description: the true yo-yo (yoyo.m, r, J, l, l_w, e) over the played range, belief pinned to TABLE II, 200 LHS draws, 60 s
duration: 60
seed: 0
seeds: 1
samples: 200
base:
  model.params.m: 0.052        # kg   (the belief: TABLE II)
  model.params.r: 0.01         # m
  model.params.l_w: 0.001      # m
  model.params.J: 6.0e-5       # kg m^2
  model.params.e: 6.5e-4       # N s/rad
factors:
  yoyo.m: {uniform: [0.035, 0.075]}          # kg
  yoyo.r: {uniform: [0.007, 0.013]}          # m
  yoyo.J: {loguniform: [3.5e-5, 1.0e-4]}     # kg m^2
  yoyo.l: {uniform: [0.07, 0.13]}            # m
  yoyo.l_w: {uniform: [0.0006, 0.0014]}      # m
  yoyo.e: {loguniform: [3.0e-4, 1.5e-3]}     # N s/rad
