# Model mismatch from the belief's side: the observer's (and the controller's) model believes J, r,
# l_w, e and m each within ±20 % of the true yo-yo, which stays TABLE II. This varies the belief,
# not the truth (for the user's own yo-yo see new-yoyo): a robot that calibrates itself
# re-identifies the same yo-yo in every scenario, so the observer's own robustness is the half
# without calibration (observer.calibration = none, a grid factor beside drop).
# 200 Latin-hypercube draws x 2, 60 s each.
#   yoyo campaign run mismatch --out runs/mismatch
#   yoyo campaign report runs/mismatch --out runs/mismatch/report
name: mismatch
description: the belief only (model.params J, r, l_w, e, m within ±20 % of TABLE II; truth TABLE II), with and without the drop calibration, 200 LHS draws x 2, 60 s
duration: 60
seed: 0
seeds: 1
samples: 200
factors:
  model.params.J: {relative: 0.2}      # kg m^2
  model.params.r: {relative: 0.2}      # m
  model.params.l_w: {relative: 0.2}    # m
  model.params.e: {relative: 0.2}      # N s/rad
  model.params.m: {relative: 0.2}      # kg
  observer.calibration: {values: [none, drop]}   # grid: the observer alone, the calibrated robot
