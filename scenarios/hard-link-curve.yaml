# Harder than the paper: the collaborator leads the robot around a 90° curve over a worse link.
#
# The link: 420 ms one way (σ 25 ms of jitter), 3 % of the messages lost in bursts of 5 on
# average, at the paper's 50 Hz. The collaborator in Tsukuba leads the robot by its hands
# 1 m forward, around a quarter circle of 1 m radius to the left and 1 m on; the operator
# in Munich loosely holds the handles, with no path of their own, and follows the forces
# that come back. What it checks: the robot does not fall, its ZMP stays 1 cm inside the
# support polygon, and the operator keeps up (the hand tracking at most twice Fig. 7's),
# with either pattern generator (slave.pattern_generator) and seeds 1 to 3.
#
# Run:       telewalk run scenarios/hard-link-curve.yaml
#            telewalk run scenarios/hard-link-curve.yaml --seed 2

schema: telewalk/scenario/v1
name: hard-link-curve
duration_s: 90
seed: 1
mode: lockstep
step_ms: 20

network:
  rate_hz: 50
  master_to_slave: {delay_ms: 420, jitter_ms: 25, loss: 0.03, burst_length: 5}
  slave_to_master: {delay_ms: 420, jitter_ms: 25, loss: 0.03, burst_length: 5}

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
  cameras: {rate_hz: 0}
  collaborator:
    role: leader
    stiffness_N_per_m: 300
    damping_Ns_per_m: 30
    path:
      - {t: 0, x: 0.0, y: 0.0, yaw: 0.0}
      - {t: 3, x: 0.0, y: 0.0, yaw: 0.0}
      - {t: 23, x: 1.0, y: 0.0, yaw: 0.0}
      - {t: 31, x: 1.383, y: 0.076, yaw: 0.3927}
      - {t: 39, x: 1.707, y: 0.293, yaw: 0.7854}
      - {t: 47, x: 1.924, y: 0.617, yaw: 1.1781}
      - {t: 55, x: 2.0, y: 1.0, yaw: 1.5708}
      - {t: 75, x: 2.0, y: 2.0, yaw: 1.5708}
