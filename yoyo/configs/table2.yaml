# TABLE II of Kojima & Iwase, "Yo-yo Motion Control based on Impulsive Luenberger Observer",
# in SI units, and the shipped controller gains: the defaults of yoyo/config.py (their one source),
# restated here for the reader; tests/twin/test_table2.py checks that every value below is the
# default. Every key is documented in the README ("Config keys").
yoyo:
  m: 0.052          # kg        52.0 g
  m_t: 52.0e-6      # kg        52.0 mg as printed (52 g is `--set yoyo.m_t=0.052`)
  r: 0.010          # m         10.0 mm
  l: 0.09364        # m         93.64 mm
  l_w: 0.001        # m         1.0 mm
  J: 6.0e-5         # kg m^2
  e: 0.00065        # N s/rad   spin friction, torque -R(theta) e theta_dot
  c: 0.1            # N m s/rad string-swing friction
  g: 9.81           # m/s^2
model:
  variant: thick
  theta_s: free
  coupling: exact
  left_length: mirror
control:            # retuned for the servo-held twin (control/energy.py docstring); the paper's
                    # law and gains (§V-B): yoyo run --config yoyo/configs/paper.yaml
  alpha0: 190.0
  kp: 300.0
  ki: 100.0
  kd: 0.0
