# The paper's controller as printed (Kojima & Iwase §IV-§V-B), on TABLE II.
#   yoyo run --config yoyo/configs/paper.yaml
# Eq. (23)/(24) pulls the hand up during the fall while E < E_d, cut at the transition; alpha from
# the PID of Eq. (25) on xi_k = V with the outer sum, E_d the energy at the first bottom, and the
# gains of §V-B. On the servo-held hand of this twin the upward pull removes energy (see
# control/energy.py), so the trick decays: this file is for comparison with the shipped law.
control:
  law: paper
  direction: pull
  xi: V
  pid_form: incremental
  E_d_ratio: 1.0
  alpha0: 30.0
  kp: 30.0
  ki: 0.1
  kd: 5.0
