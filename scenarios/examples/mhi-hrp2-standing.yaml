# Both sites of the paper, standing: the operator at the mobile haptic interface in
# Munich, the HRP-2-class robot in Tsukuba, ~280 ms round trip at 50 Hz between them.
#
# The operator holds the handles and leans 10 cm forward and back; the forces go to
# the robot's hands (eq. 4 with M = Λ, eq. 7), whose poses come back and are shown
# through eq. (9). The collaborator holds the robot's hands loosely. The robot stands
# here (slave.walking: false); scenarios/walk-together.yaml is the walking pair.
#
# Run:       telewalk run scenarios/examples/mhi-hrp2-standing.yaml --out runs/mhi-hrp2

schema: telewalk/scenario/v1
name: mhi-hrp2-standing
duration_s: 10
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
      - {t: 2, x: 0.0}
      - {t: 4, x: 0.1}
      - {t: 6, x: 0.1}
      - {t: 8, x: 0.0}

slave:
  robot: hrp2
  walking: false
  cameras: {rate_hz: 5, width: 320, height: 240}
  collaborator:
    role: follower
    stiffness_N_per_m: 100
    damping_Ns_per_m: 20
