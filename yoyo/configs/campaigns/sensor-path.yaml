# The user's own force sensor: the TRUE sensor path (sensor.*) varied while the yo-yo stays
# TABLE II: transport delay, a first-order low-pass (a grid), a bias left after tare, white noise
# and the sample rate (at most run.control_rate = 1 kHz). The robot knows its data sheet (delay,
# low-pass, rate are config it reads); the bias and the noise it has to live with.
# 200 Latin-hypercube draws x 5 low-pass settings, 60 s each.
#   yoyo campaign run sensor-path --out runs/sensor-path
#   yoyo campaign report runs/sensor-path --out runs/sensor-path/report
name: sensor-path
description: sensor.delay, lowpass (grid), bias, noise, rate of the true sensor, TABLE II yo-yo, 40 LHS draws x 5 low-pass, 60 s
duration: 60
seed: 0
seeds: 1
samples: 40
factors:
  sensor.delay: {uniform: [0.0, 0.005]}           # s
  sensor.bias: {uniform: [-0.2, 0.2]}             # N
  sensor.noise: {loguniform: [0.002, 0.02]}       # N (std)
  sensor.rate: {uniform: [250.0, 1000.0]}         # Hz
  sensor.lowpass: {values: [0.0, 500.0, 200.0, 100.0, 50.0]}   # Hz (0: off)
