# Model mismatch: the observer's (and the controller's) model believes J, r, l_w, e and m each
# within ±20 % of the true yo-yo (TABLE II); 200 Latin-hypercube draws, 60 s each.
#   yoyo campaign run mismatch --out runs/mismatch
#   yoyo campaign report runs/mismatch --out runs/mismatch/report
name: mismatch
description: model.params J, r, l_w, e, m each uniform within ±20 % of TABLE II, 200 LHS draws, 60 s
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
