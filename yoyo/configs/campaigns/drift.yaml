# The yo-yo changing while it plays: the TRUE yo-yo's spin friction ramps and steps, its axle's
# Coulomb friction steps and its string creeps (drift.*), each drawn over its range, on TABLE II's
# yo-yo with the default drop self-calibration. The robot re-identifies e on line or believes its
# drop throughout (observer.online, a grid factor). This varies the truth over time, not the
# belief. 60 Latin-hypercube draws x 2, 120 s each.
#   yoyo campaign run drift --out runs/drift
#   yoyo campaign report runs/drift --out runs/drift/report
name: drift
description: the true yo-yo drifting (drift.friction_rate, friction_step, coulomb_step, string_rate and the step times), with and without on-line re-identification, 60 LHS draws x 2, 120 s
duration: 120
seed: 0
seeds: 1
samples: 60
factors:
  drift.friction_rate: {uniform: [0.0, 0.4]}          # 1/min  (0.4: +80 % over 120 s)
  drift.friction_step: {uniform: [0.0, 1.0]}          # -      (e x 1..2 at the step)
  drift.friction_step_time: {uniform: [20.0, 100.0]}  # s
  drift.coulomb_step: {uniform: [0.0, 3.0]}           # -      (Coulomb x 1..4 at the step)
  drift.coulomb_step_time: {uniform: [20.0, 100.0]}   # s
  drift.string_rate: {uniform: [0.0, 0.01]}           # 1/min  (+2 % over 120 s)
  observer.online: {values: [window, "off"]}          # grid: re-identify on line, or not
