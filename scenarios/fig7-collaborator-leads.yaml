# The paper's Fig. 7 (Sec. V-B): the collaborator leads.
#
# The collaborator in Tsukuba leads the robot by its hands 2 m forward and back; the robot
# steps after them (Sec. III-D), and the operator in Munich, loosely holding the handles,
# has no path of their own: they stand where they start and are guided by the forces that
# come back over the link. The paper finds the end-effector tracking "equally good" as in
# Fig. 6, and less low-frequency oscillation of the robot's body.
#
# Run:       telewalk run scenarios/fig7-collaborator-leads.yaml

schema: telewalk/scenario/v1
name: fig7-collaborator-leads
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
    role: follower
    stiffness_N_per_m: 100
    damping_Ns_per_m: 20

slave:
  robot: hrp2
  pattern_generator: preview
  # The head cameras: their images go over the link to the operator's head-mounted display.
  cameras: {rate_hz: 5, width: 320, height: 240}
  collaborator:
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
