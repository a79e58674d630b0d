# Sensor imperfections and faults, all at once at levels drawn independently (Latin hypercube),
# from off up to the levels of the fault list of the closed-loop issue (30% missed bottoms,
# 0.2 Hz spurious pulses of 0.3 N, 10 Hz spikes of 1 N, 5% dropped samples, 1 ms jitter,
# 0.01 N/sqrt(s) bias drift, 3 ms command delay, a hand kick at 30 s); the sensitivity ranking of
# the report says which of them matter. 200 draws, 60 s each.
#   yoyo campaign run sensor-faults --out runs/sensor-faults
#   yoyo campaign report runs/sensor-faults --out runs/sensor-faults/report
name: sensor-faults
description: sensor.* and faults.* from off to the closed-loop issue's levels, all at once, 200 LHS draws, 60 s
duration: 60
seed: 0
seeds: 1
samples: 200
base:
  faults.hand_kick: [30.0]                           # s; its size is a factor (0: no kick)
  faults.spurious_size: 0.3                          # N
  faults.spike_size: 1.0                             # N
factors:
  sensor.noise: {loguniform: [0.002, 0.02]}          # N (white noise std; default 0.005)
  sensor.bias: {uniform: [-0.1, 0.1]}                # N
  faults.missed_bottoms: {uniform: [0.0, 0.3]}       # probability a bottom pulse is not seen
  faults.spurious_pulses: {uniform: [0.0, 0.2]}      # Hz
  faults.spikes: {uniform: [0.0, 10.0]}              # Hz (single-sample spikes)
  faults.sample_drop: {uniform: [0.0, 0.05]}         # probability a sample is dropped
  faults.timestamp_jitter: {uniform: [0.0, 0.001]}   # s (std)
  faults.bias_drift: {uniform: [0.0, 0.01]}          # N/sqrt(s)
  faults.command_delay: {uniform: [0.0, 0.003]}      # s
  faults.kick_impulse: {uniform: [0.0, 0.005]}       # N s
