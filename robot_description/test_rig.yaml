# test_rig — the single-link test rig of thesis chapter 4: a P3-type drive turning a
# holder about a horizontal axis; q = 0 hangs the holder straight down. Same value
# format and rules as manip3.yaml. The joint turns about -y like the arm's shoulder.
#
# Plausible ranges (manip.model.schema.PLAUSIBLE), by unit: a positive value at least the first
# number, any value at most the second in magnitude; outside them a value is refused.
#  m: 1e-09 .. 10; kg: 0.0001 .. 1000; kg m^2: 1e-09 .. 100; rad: 1e-06 .. 100
#  rad/s: 1e-06 .. 100; rad/s^2: 0.001 .. 10000; counts/rev: 4 .. 16777216
#  m/s^2: 0.1 .. 100; N m/A: 0.0001 .. 100; V s/rad: 0.0001 .. 100; ohm: 0.001 .. 10000
#  N m s/rad: 1e-06 .. 1000; N m: 1e-06 .. 1000; 1: 0.001 .. 10000; Hz: 10 .. 10000
#  V: 0.1 .. 32.767; s: 1e-06 .. 3600; V/rad, V/(rad s), V s/rad: 1e-09 .. 1e+06

schema_version: 1
name: test_rig
kind: single_link
description: "Single-link test rig (thesis chapter 4): P3 drive with a holder"

gravity: {value: 9.81, unit: m/s^2, source: "decision: g along -z"}

geometry:
  pivot_height: {value: 0.3, unit: m, source: "decision: height of the drive axis above the table (display only, no dynamic effect)"}
  length: {value: 0.15, unit: m, source: "decision: holder length, twice the COG distance x_T"}

joints:
  - name: holder
    position_limits: {value: [-3.5, 3.5], unit: rad, source: "decision: the test movement reaches 3 rad"}
    velocity_limit: {value: 3.0, unit: rad/s, source: "decision (parameters.md §3b)"}
    acceleration_limit: {value: 10.0, unit: rad/s^2, source: "decision (parameters.md §3b)"}
    encoder_resolution: {value: 63488, unit: counts/rev, source: "decision: 512-line quadrature encoder (2048 counts) on the motor shaft behind a 1/31 gear"}
    drive: P3
    pid: {value: [10.0, 0.03, 0.3], unit: "V/rad, V/(rad s), V s/rad", source: "Table 2"}

links:
  - name: holder
    mass: {value: 0.884, unit: kg, estimated: false, source: "chapter 4: m_T"}
    com: {value: [0.0, 0.0, -0.075], unit: m, source: "chapter 4: x_T along the hanging holder"}
    inertia: {value: [0.0044, 0.0044, 0.0001, 0.0, 0.0, 0.0], unit: kg m^2, source: "chapter 4: 0.0044 about the COG for the turning axis (y); decision: same for x, 1e-4 along the holder"}

drives:
  P3:
    k_phi: {value: 1.78, unit: N m/A, source: "Table 11"}
    c_phi: {value: 1.473, unit: V s/rad, source: "Table 11"}
    resistance: {value: 12.2, unit: ohm, source: "Table 11"}
    viscous: {value: 0.018, unit: N m s/rad, source: "Table 11"}
    coulomb: {value: 0.278, unit: N m, source: "decision: Table 9 average (Table 11 prints 0.028), parameters.md §6"}
    rotor_inertia: {value: 0.05, unit: kg m^2, source: "Table 11"}
    gear_ratio: {value: 1.0, unit: "1", source: "decision: the 1/31 gear is inside the joint-side drive model"}

friction:
  plant_set: drive
  smooth_sign_width: {value: 0.01, unit: rad/s, source: "decision: sign(v) ~ tanh(v/width) in simulation"}
  sets:
    thesis_rig_viscous:
      viscous: {value: [5.5], unit: N m s/rad, source: "chapter 4: b = 5.5, the thesis's tuning value in its own scaling"}
      coulomb: {value: [0.0], unit: N m, source: "chapter 4: viscous only"}

control:
  rate: {value: 1000.0, unit: Hz, source: "decision: 1 kHz control loop"}
  supply_voltage: {value: 24.0, unit: V, source: "decision: +-24 V supply limit"}
  derivative_filter_time_constant: {value: 0.002, unit: s, source: "decision: first-order filter on the D term"}
  feedforward_sign_width: {value: 0.005, unit: rad/s, source: "decision: the feedforward's Coulomb sign is tanh(dq_ref / width), so its voltage ramps through a reversal instead of stepping ~4 V (half the simulated plant's friction width: bench/bench_feedforward.py)"}

movements:
  test:
    poses: {value: [[0.0], [1.0], [2.0], [3.0], [2.0], [1.0], [0.0]], unit: rad, source: "chapter 4: 0 -> 1 -> 2 -> 3 rad and back"}
    segment_duration: {value: 2.0, unit: s, source: "decision: the thesis gives none"}

visual:
  base_radius: {value: 0.05, unit: m, source: "decision (display only)"}
  base_height: {value: 0.03, unit: m, source: "decision (display only)"}
  column_radius: {value: 0.02, unit: m, source: "decision (display only): the stand"}
  arm_radius: {value: 0.012, unit: m, source: "decision (display only)"}
  joint_radius: {value: 0.03, unit: m, source: "decision (display only): the drive"}
  tool_radius: {value: 0.01, unit: m, source: "decision (display only)"}
