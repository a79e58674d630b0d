# A first try of `yoyo campaign` (and the campaign tests' shape): six short scenarios.
#   yoyo campaign run smoke --out runs/smoke
#   yoyo campaign report runs/smoke --out runs/smoke/report
name: smoke
description: six 4 s closed-loop runs, model J and sensor noise sampled, detector median on/off
duration: 4            # s per scenario (about five bottoms)
seed: 0
seeds: 1
samples: 3
factors:
  model.params.J: {relative: 0.2}              # what the observer believes, ±20 % of yoyo.J
  sensor.noise: {loguniform: [0.002, 0.02]}    # N
  detector.median: {values: [true, false]}
