# The master site alone (paper Sec. IV): the mobile haptic interface held by the
# simulated operator, who walks 3 m forward and back; the robot is a loopback that
# returns the master's own handle poses over the link, one round trip (~280 ms) late.
#
# Eq. (8) runs in the MasterAdmittance FMU, eq. (9) composes the received hand poses
# with the base pose, the base follows the handles (Fig. 4).
#
# Run:       telewalk run scenarios/examples/mhi-loopback.yaml --out runs/mhi-loopback

schema: telewalk/scenario/v1
name: mhi-loopback
duration_s: 24
seed: 1
mode: lockstep
step_ms: 20

network:
  rate_hz: 50
  master_to_slave: {delay_ms: 140, jitter_ms: 2, loss: 0.005}
  slave_to_master: {delay_ms: 140, jitter_ms: 2, loss: 0.005}

master:
  device: mhi
  admittance:                # eq. (8); the delayed loop needs this much damping
    mass_kg: 2.0
    damping_Ns_per_m: 150.0
    stiffness_N_per_m: 300.0
  operator:
    role: leader
    stiffness_N_per_m: 300
    damping_Ns_per_m: 30
    path:
      - {t: 0, x: 0.0}
      - {t: 1, x: 0.0}
      - {t: 11, x: 3.0}
      - {t: 12, x: 3.0}
      - {t: 22, x: 0.0}

slave:
  robot: loopback
