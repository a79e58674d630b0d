# The robot as it was before it calibrated itself: the observer's model believes model.params
# (TABLE II unless --set otherwise), with the integral gain tuned for that model.
#   yoyo run --config yoyo/configs/uncalibrated.yaml
# Anything not set here takes the default (yoyo/configs/table2.yaml, yoyo/config.py).
observer:
  calibration: none
control:
  ki: 60.0          # 100 (the default) over-drives the uncalibrated model's alternating energy error
