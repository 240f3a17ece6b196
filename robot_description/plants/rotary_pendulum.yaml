# rotary_pendulum: the KRi PP-300 rotary (Furuta) pendulum of van den Berg's report (TU/e DCT
# 2003.056), setup 1. A DC motor turns the arm about a vertical axis; the rod at the arm's tip
# swings freely about the arm's long axis. Sources cite fact sheet 001 (its line numbers point
# into the report's text); "placeholder" marks the values the report failed to identify
# (Table 3.3): manip's own identification (docs/plants.md §1.3) recovers them on the simulated
# plant. Angles: the pendulum 0 hanging down, pi upright (the report's convention, L591).
#
# Units and their plausible ranges are those of the arm's file plus N, N s/m, m/s, u (the PWM
# command), N m/u and 1/s (manip.plants.params.UNITS).

schema_version: 1
name: rotary_pendulum
kind: rotary_pendulum
description: "KRi PP-300 rotary inverted pendulum, setup 1 (van den Berg 2003)"
document: "van den Berg, Introduction to the control of an inverted pendulum setup, TU/e DCT 2003.056"

gravity: {value: 9.81, unit: m/s^2, source: "decision: not stated in the report (sheet 001 §2)"}
rate: {value: 100.0, unit: Hz, source: "sheet 001 §1: the control function runs every 0.01 s, L329"}

links:
  - name: arm
    mass: {value: 0.15, unit: kg, source: "placeholder: arm mass not given; lumped at the axis, where it has no dynamic effect"}
    com: {value: [0.0, 0.0, 0.0], unit: m, source: "placeholder: on the vertical axis"}
    inertia: {value: [0.001, 0.001, 0.002, 0.0, 0.0, 0.0], unit: kg m^2, source: "placeholder: J_z0 = 2e-3 about the axis (sheet 001 §6); a flat arm for the other two"}
  - name: pendulum
    mass: {value: 0.0274, unit: kg, source: "sheet 001 §2: m1, L743-749 (manufacturer)"}
    com: {value: [0.0, 0.0, -0.145], unit: m, source: "sheet 001 §2: l1 = 145 mm, L743-749 (manufacturer)"}
    inertia: {value: [0.000210915, 0.000210915, 1.2e-07, 0.0, 0.0, 0.0], unit: kg m^2, source: "derived: J_x1 = J_r1 - m1 l1^2 (Table D.1 setup 1) about the arm's axis; decision: the same across (a thin rod), 3 mm radius along it"}

joints:
  - name: arm
    type: revolute
    parent: world
    origin: {value: [0.0, 0.0, 0.3], unit: m, source: "decision: height of the arm above the table (display only)"}
    axis: [0.0, 0.0, 1.0]
    actuated: true
    limits: {value: [-6.283, 6.283], unit: rad, source: "decision: a turn each way, the safety routine the report asks for (L1197)"}
    velocity_limit: {value: 20.0, unit: rad/s, source: "decision: the arm's speed stop"}
    friction:
      viscous: {value: 0.01, unit: N m s/rad, source: "placeholder: C0 (Table 3.3 failed)"}
      coulomb: {value: 0.1, unit: N m, source: "placeholder: K_f, 50 input units (Table 3.3 failed)"}
      static: {value: 0.13, unit: N m, source: "placeholder: 65 input units, the setup-1 dead zone (Table 3.1, L677-681)"}
      stick_speed: {value: 0.01, unit: rad/s, source: "decision: Karnopp band"}
    sensor:
      kind: encoder
      resolution: {value: 6528, unit: counts/rev, source: "sheet 001 §1: setup 1, App. B L1411-1449"}
  - name: pendulum
    type: revolute
    parent: arm
    origin: {value: [0.1517, 0.0, 0.0], unit: m, source: "sheet 001 §2: l0 = 151.7 mm, L743-749 (measured)"}
    axis: [1.0, 0.0, 0.0]
    actuated: false
    velocity_limit: {value: 30.0, unit: rad/s, source: "decision: faster than a fall from upright (about 13 rad/s)"}
    friction:
      viscous: {value: 7.81e-05, unit: N m s/rad, source: "sheet 001 §2: C1 setup 1, Table D.1 L1499"}
    sensor:
      kind: potentiometer
      step: {value: 0.006126106, unit: rad, source: "sheet 001 §1: setup 1, 0.351 deg/count, L599-603"}
      blind_zone: {value: [4.3965, 4.4140], unit: rad, source: "decision: 1 deg of crossing-over noise at the setup-1 crossover, 252.4 deg (L603-605, L1317-1321)"}

input:
  kind: pwm
  joint: arm
  gain: {value: 0.002, unit: N m/u, source: "placeholder: K_t K_u / R_a (Table 3.3 failed)"}
  back_emf: {value: 0.02, unit: N m s/rad, source: "placeholder: K_t K_b / R_a (Table 3.3 failed)"}
  limit: {value: 250.0, unit: u, source: "decision: U_max (not stated; the calibration used up to 70, App. C L1463)"}
  step: {value: 1.0, unit: u, source: "decision: the board's command is a whole number"}

document_model:
  J_r1: {value: 0.000787, unit: kg m^2, source: "Table D.1 L1489-1499: setup 1, the mean of 6 runs"}
  C1: {value: 7.81e-05, unit: N m s/rad, source: "Table D.1 L1499: setup 1"}
  J_r1_setup2: {value: 0.0007882, unit: kg m^2, source: "Table D.1 L1499: setup 2, the mean of 4 runs"}
  C1_setup2: {value: 6.54e-05, unit: N m s/rad, source: "Table D.1 L1499: setup 2"}
  pot_step_setup2: {value: 0.005759587, unit: rad, source: "sheet 001 §1: setup 2, 0.330 deg/count, L591-603"}
  blind_start_setup2: {value: 4.021238597, unit: rad, source: "sheet 001 §1: setup 2 blind zone from 230.4 deg, L1367-1383"}
  blind_end_setup2: {value: 4.419173182, unit: rad, source: "sheet 001 §1: setup 2 blind zone to 253.2 deg"}
  lowpass_cutoff: {value: 1.67, unit: "1/s", source: "sheet 001 §4: the free-swing filter, 1.67 Hz (first order, filtfilt), L743-781"}
  dead_zone_setup1: {value: 65.0, unit: u, source: "sheet 001 §1: keep |u| above 65 (setup 1), L677-681"}
