# The textbook 1-DOF force–position bilateral teleoperation, over the paper's link.
#
# Master site: the simulated operator (a spring–damper toward an intended path)
# pushes a handle of mass master.mass_1dof.mass_kg; the operator's force goes to
# the slave, and a PD servo pulls the handle toward the slave position that comes
# back, so the operator feels the wall through the position error.
# Slave site: a virtual mass under admittance, eq. (4) M r̈ + B ṙ = f, driven by
# the received force, touches a wall at x = 0.10 m and returns its position.
#
# The operator pushes forward to x = 0.25 m over 3 s (the slave stops at the
# wall), holds, and comes back at the end. At t = 6 s the loss rises tenfold.
#
# Link settings to try (network.master_to_slave / slave_to_master):
#   - delay_ms: 140 (the paper, ~280 ms round trip), 20 (the smallest lockstep
#     allows with jitter 0 and step_ms 20: delay_ms - 3*jitter_ms >= step_ms),
#     500 (a force–position loop without passivity against a stiff wall starts to
#     bounce); delay 0 needs mode: realtime;
#   - jitter_ms: 0 .. delay_ms/3 (a normal truncated at ±3σ);
#   - loss: 0, 0.05, 0.2 and burst_length: 1 (independent) vs 5 (bursts);
#   - rates_hz: {master/out: 100} to send the force faster than the 50 Hz link;
#   - slave.mass_1dof.environment: kind spring, or a softer stiffness_N_per_m.
#
# Validate:  python -m orchestrator.scenario scenarios/examples/bilateral-1dof.yaml
# Run:       telewalk run scenarios/examples/bilateral-1dof.yaml --out runs/bilateral-1dof

schema: telewalk/scenario/v1
name: bilateral-1dof
duration_s: 10
seed: 1
mode: lockstep
step_ms: 20
coupling: end_effector

network:
  rate_hz: 50
  master_to_slave: {delay_ms: 140, jitter_ms: 2, loss: 0.005, burst_length: 1.0}
  slave_to_master: {delay_ms: 140, jitter_ms: 2, loss: 0.005, burst_length: 1.0}
  rates_hz: {}

master:
  device: mass_1dof
  mass_1dof:
    mass_kg: 2.0
    position_kp_N_per_m: 4000
    position_kd_Ns_per_m: 150
    publish_hz: 50
  operator:
    role: leader
    stiffness_N_per_m: 300
    damping_Ns_per_m: 30
    path:                      # x of the handle, m; held after the last point
      - {t: 0, x: 0.0}
      - {t: 3, x: 0.25}
      - {t: 8, x: 0.25}
      - {t: 10, x: 0.0}

slave:
  robot: mass_1dof
  mass_1dof:
    mass_kg: 2.0               # M of eq. (4)
    damping_Ns_per_m: 40       # B of eq. (4)
    publish_hz: 50
    environment:
      kind: wall
      position_m: 0.10
      stiffness_N_per_m: 2000
      damping_Ns_per_m: 10

events:
  - {t: 6, set: {network.master_to_slave.loss: 0.05, network.slave_to_master.loss: 0.05}}
