# The paper's Fig. 6 (Sec. V-B): the operator leads.
#
# The operator in Munich, at the mobile haptic interface, walks 2 m forward, waits and walks
# back, applying most of the force; the collaborator in Tsukuba loosely holds the robot's
# hands and has no path of their own: they stand where they start and move only by what they
# feel through the hands. The forces cross the link to the HRP-2-class robot's hands (eq. 4,
# 7); the hands give way and the step decision (Sec. III-D) walks the robot after them.
# The paper's findings this run measures: the hands track each other closely while the
# bodies deviate (the hand tracking RMS well below the body deviation), and the robot's body
# oscillates at low frequency (the operator's arms act as a spring between the bodies).
#
# Run:       telewalk run scenarios/fig6-operator-leads.yaml

schema: telewalk/scenario/v1
name: fig6-operator-leads
duration_s: 100
seed: 1
mode: lockstep
step_ms: 20

# The link of Sec. V-A: 50 Hz, about 280 ms round trip, under 1 % loss.
network:
  rate_hz: 50
  master_to_slave: {delay_ms: 140, jitter_ms: 2, loss: 0.005}
  slave_to_master: {delay_ms: 140, jitter_ms: 2, loss: 0.005}

master:
  device: mhi
  admittance:
    mass_kg: 2.0
    damping_Ns_per_m: 150.0
    stiffness_N_per_m: 300.0
  operator:
    role: leader
    stiffness_N_per_m: 300
    damping_Ns_per_m: 30
    path:
      - {t: 0, x: 0.0}
      - {t: 3, x: 0.0}
      - {t: 13, x: 0.3}
      - {t: 43, x: 2.0}
      - {t: 51, x: 2.0}
      - {t: 61, x: 1.7}
      - {t: 91, x: 0.0}

slave:
  robot: hrp2
  pattern_generator: preview
  # The head cameras: their images go over the link to the operator's head-mounted display.
  cameras: {rate_hz: 5, width: 320, height: 240}
  collaborator:
    role: follower
    stiffness_N_per_m: 100
    damping_Ns_per_m: 20
