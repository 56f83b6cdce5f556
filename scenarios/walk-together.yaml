# The operator leads the robot about 2 m forward and back (paper Sec. III-C/D).
#
# The operator at the mobile haptic interface walks 2 m forward, waits, and walks back,
# holding the handles; the forces cross the paper's link (50 Hz, ~280 ms round trip,
# 0.5 % loss each way) to the HRP-2-class robot's hands (eq. 7). The hands give way, and
# the step decision (Sec. III-D) plans steps that bring them back to where they are held
# comfortably: the robot walks after the operator, in the planner mode of the paper
# (Kajita's preview control, a queue of four footprints, 0.8 s steps). The collaborator
# holds the robot's hands loosely and follows.
#
# Run:       telewalk run scenarios/walk-together.yaml --out runs/walk-together

schema: telewalk/scenario/v1
name: walk-together
duration_s: 100
seed: 1
mode: lockstep
step_ms: 20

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
  walking: true
  pattern_generator: preview
  cameras: {rate_hz: 0}
  collaborator:
    role: follower
    stiffness_N_per_m: 100
    damping_Ns_per_m: 20
