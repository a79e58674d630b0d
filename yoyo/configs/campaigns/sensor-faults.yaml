# Sensor imperfections and faults: the force sensor's noise, bias, low-pass and delay, and the
# faults.* section (missed bottoms, spurious pulses, spikes, dropped samples, timestamp jitter,
# bias drift, saturation, command delay, a kick of the hand), 200 Latin-hypercube draws, 60 s.
# Ranges: from the clean sensor (0) to a bad one; the bottom pulse is ~0.8 N at 40 rad/s and
# ~0.13 N at 16 rad/s (detector.threshold 0.1 N), so sizes are set against those.
#   yoyo campaign run sensor-faults --out runs/sensor-faults
#   yoyo campaign report runs/sensor-faults --out runs/sensor-faults/report
name: sensor-faults
description: sensor.* and faults.* knobs sampled over clean..bad, hand kick on/off, 200 LHS draws, 60 s
duration: 60
seed: 0
seeds: 1
samples: 200
factors:
  sensor.noise: {loguniform: [0.001, 0.05]}          # N (white noise std)
  sensor.bias: {uniform: [-0.2, 0.2]}                # N
  sensor.lowpass: {values: [0.0, 100.0]}             # Hz (0: off)
  sensor.delay: {uniform: [0.0, 0.01]}               # s
  faults.missed_bottoms: {uniform: [0.0, 0.5]}       # probability a bottom pulse is not seen
  faults.spurious_pulses: {uniform: [0.0, 1.0]}      # Hz
  faults.spurious_size: {uniform: [0.05, 1.0]}       # N
  faults.spurious_width: {uniform: [0.005, 0.05]}    # s
  faults.spikes: {uniform: [0.0, 20.0]}              # Hz (single-sample spikes)
  faults.spike_size: {uniform: [0.1, 5.0]}           # N
  faults.sample_drop: {uniform: [0.0, 0.2]}          # probability a sample is dropped
  faults.timestamp_jitter: {uniform: [0.0, 0.0005]}  # s (std)
  faults.bias_drift: {uniform: [-0.05, 0.05]}        # N/s
  faults.saturation: {uniform: [1.0, 5.0]}           # N (sensor full scale)
  faults.command_delay: {uniform: [0.0, 0.01]}       # s
  faults.kick_impulse: {uniform: [0.0, 0.02]}        # N s
  faults.hand_kick: {values: [[], [20.0, 40.0]]}     # s (times of the kicks)
