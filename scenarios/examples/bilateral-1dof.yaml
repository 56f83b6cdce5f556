# The textbook 1-DOF force–position bilateral teleoperation, over the paper's link:
# the coupling of Sec. II (forces go to the slave, positions come back) on one axis.
#
# Master site: the simulated operator, a spring–damper toward an intended path,
# pushes a handle of mass master.mass_1dof.mass_kg. The admittance of eq. (8),
# ẍΔ = M⁻¹(f − BẋΔ − KxΔ), gives an offset xΔ; eq. (9) (no mobile base) sets the
# desired handle position xd = xΔ + xS, with xS the slave position received; a PD
# servo drives the handle there. The operator's force f is what is sent.
# Slave site: a virtual mass under the admittance of eq. (4), M r̈ + B ṙ = f, with
# f the received force plus the measured contact force of a wall at x = 0.10 m.
# Its position r is sent back. At the wall the slave stops and the operator feels
# it through K: the handle rests at xS + f/K.
#
# The operator pushes forward to x = 0.25 m over 3 s, holds, comes back between
# 8 and 10 s. At t = 6 s the loss rises tenfold (an event).
#
# Link settings to try (network.master_to_slave / slave_to_master):
#   - delay_ms: 140 (the paper, about 280 ms round trip); 20 (the smallest that
#     lockstep allows with jitter 0 and step_ms 20: delay_ms − 3·jitter_ms ≥
#     step_ms); longer delays (600) make the slave overshoot; delay 0 needs
#     mode: realtime;
#   - jitter_ms: 0 .. delay_ms/3 (a normal truncated at ±3σ);
#   - loss: 0, 0.05, 0.2 and burst_length: 1 (independent) vs 5 (bursts);
#   - rates_hz: {master/out: 100} to send the force faster than the 50 Hz link;
#   - master.admittance.stiffness_N_per_m: 0, and the operator no longer feels
#     the wall; slave.mass_1dof.environment: kind spring, or a softer wall.
#
# Validate:  telewalk validate scenarios/examples/bilateral-1dof.yaml
# Run:       telewalk run scenarios/examples/bilateral-1dof.yaml --out runs/bilateral-1dof

schema: telewalk/scenario/v1
name: bilateral-1dof
duration_s: 12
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
  admittance:                  # eq. (8) on the handle's axis; K > 0 lets the operator feel the wall
    mass_kg: 2.0
    damping_Ns_per_m: 40.0
    stiffness_N_per_m: 150.0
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
    damping_Ns_per_m: 80       # B of eq. (4)
    publish_hz: 50
    environment:
      kind: wall
      position_m: 0.10
      stiffness_N_per_m: 2000
      damping_Ns_per_m: 10

events:
  - {t: 6, set: {network.master_to_slave.loss: 0.05, network.slave_to_master.loss: 0.05}}
