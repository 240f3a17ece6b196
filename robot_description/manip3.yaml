# manip3 — the 3-DOF RRR arm of M. Šuranský, "Modelling, identification and control of
# robotic manipulator", master's thesis, Brno University of Technology, 2013.
#
# The single source of every number of the arm. Every value is a mapping
#   {value: ..., unit: ..., source: ...}
# where `source` names the thesis table/equation or says "decision" (ours, see
# docs/parameters.md, whose § numbers the sources cite). The loader
# (manip.model.params) refuses unknown, missing or duplicate keys, wrong units, NaN/inf and
# physically impossible values.
#
# Plausible ranges (manip.model.schema.PLAUSIBLE), by unit: a positive value at least the first
# number, any value at most the second in magnitude; outside them a value is refused.
#  m: 1e-09 .. 10; kg: 0.0001 .. 1000; kg m^2: 1e-09 .. 100; rad: 1e-06 .. 100
#  rad/s: 1e-06 .. 100; rad/s^2: 0.001 .. 10000; counts/rev: 4 .. 16777216
#  m/s^2: 0.1 .. 100; N m/A: 0.0001 .. 100; V s/rad: 0.0001 .. 100; ohm: 0.001 .. 10000
#  N m s/rad: 1e-06 .. 1000; N m: 1e-06 .. 1000; 1: 0.001 .. 10000; Hz: 10 .. 10000
#  V: 0.1 .. 32.767; s: 1e-06 .. 3600; V/rad, V/(rad s), V s/rad: 1e-09 .. 1e+06
#
# Joint convention (decision, parameters.md §3): world z up, origin on the base axis at
# table height; q = (0, 0, 0) hangs arms 2 and 3 straight down; q1 about +z; q2 and q3
# about -y at q1 = 0 (positive q2 swings the arm outward towards +x and up).

schema_version: 1
name: manip3
kind: rrr_arm
description: "3-DOF RRR educational arm: rotating column (P1), shoulder (P2), elbow (P3)"

gravity: {value: 9.81, unit: m/s^2, source: "decision: g along -z, as the outside reference (parameters.md §11)"}

geometry:
  L1: {value: 0.485, unit: m, source: "Table 12: base to shoulder height"}
  L2: {value: 0.180, unit: m, source: "Table 12: shoulder to elbow"}
  L3: {value: 0.180, unit: m, source: "decision: Table 12 (Table 16 says 0.185), parameters.md §2"}
  ik_singular_band: {value: 1.0e-6, unit: m, source: "decision: the band 'lim' of eq. 5.18-5.20 around full stretch"}

# Standard DH table reproducing the convention above (our derivation, parameters.md §3,
# not the thesis's Table 16). The loader checks it against `geometry`.
dh:
  - {theta_offset: {value: 0.0, unit: rad, source: "decision"}, d: {value: 0.485, unit: m, source: "= L1"}, a: {value: 0.0, unit: m, source: "decision"}, alpha: {value: 1.5707963267948966, unit: rad, source: "decision: +pi/2"}}
  - {theta_offset: {value: -1.5707963267948966, unit: rad, source: "decision: -pi/2"}, d: {value: 0.0, unit: m, source: "decision"}, a: {value: 0.180, unit: m, source: "= L2"}, alpha: {value: 0.0, unit: rad, source: "decision"}}
  - {theta_offset: {value: 0.0, unit: rad, source: "decision"}, d: {value: 0.0, unit: m, source: "decision"}, a: {value: 0.180, unit: m, source: "= L3"}, alpha: {value: 0.0, unit: rad, source: "decision"}}

joints:
  - name: column
    position_limits: {value: [-3.0, 3.0], unit: rad, source: "decision (parameters.md §3b)"}
    velocity_limit: {value: 3.0, unit: rad/s, source: "decision (parameters.md §3b)"}
    acceleration_limit: {value: 10.0, unit: rad/s^2, source: "decision (parameters.md §3b)"}
    encoder_resolution: {value: 63488, unit: counts/rev, source: "decision: 512-line quadrature encoder (2048 counts) on the motor shaft behind a 1/31 gear"}
    drive: P1P2_refined
    pid: {value: [25.0, 0.9, 0.03], unit: "V/rad, V/(rad s), V s/rad", source: "Table 19"}
  - name: shoulder
    position_limits: {value: [-2.0, 2.0], unit: rad, source: "decision (parameters.md §3b)"}
    velocity_limit: {value: 3.0, unit: rad/s, source: "decision (parameters.md §3b)"}
    acceleration_limit: {value: 10.0, unit: rad/s^2, source: "decision (parameters.md §3b)"}
    encoder_resolution: {value: 63488, unit: counts/rev, source: "decision: as the column"}
    drive: P1P2_refined
    pid: {value: [10.5, 0.6, 0.03], unit: "V/rad, V/(rad s), V s/rad", source: "Table 19"}
  - name: elbow
    position_limits: {value: [-2.6, 2.6], unit: rad, source: "decision (parameters.md §3b)"}
    velocity_limit: {value: 3.0, unit: rad/s, source: "decision (parameters.md §3b)"}
    acceleration_limit: {value: 10.0, unit: rad/s^2, source: "decision (parameters.md §3b)"}
    encoder_resolution: {value: 63488, unit: counts/rev, source: "decision: as the column"}
    drive: P3
    pid: {value: [18.3, 0.11, 0.01], unit: "V/rad, V/(rad s), V s/rad", source: "Table 19"}

# Inertial parameters of the moving links in our frames (origin at the link's proximal
# joint, axes = base axes at q = 0). Inertia about the centre of gravity as
# [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]; products of inertia are neglected by the thesis.
links:
  - name: column
    mass: {value: 11.947709639706664, unit: kg, estimated: true, source: "decision: uniform slender rod m = 12*mean(Ixx, Iyy)/L1^2 (parameters.md §4)"}
    com: {value: [-0.0101, -0.0125, 0.2467], unit: m, source: "Table 14 moved to the proximal frame (parameters.md §4)"}
    inertia: {value: [0.2324, 0.236, 0.0232, 0.0, 0.0, 0.0], unit: kg m^2, source: "Table 13"}
  - name: upper_arm
    mass: {value: 0.9074074074074074, unit: kg, estimated: true, source: "decision: uniform slender rod m = 12*mean(Ixx, Iyy)/L2^2 (parameters.md §4)"}
    com: {value: [-0.0069, 0.0, -0.0813], unit: m, source: "Table 14 moved to the proximal frame (parameters.md §4)"}
    # Table 13 as published violates the triangle inequality (0.0024 + 0.00001 < 0.0025)
    # but is consistent within its printed two digits; kept as published so the model
    # matches the thesis and the outside reference (a physical Izz = 1e-4 would move the
    # torques by up to 4e-4 N m).
    inertia: {value: [0.0025, 0.0024, 0.00001, 0.0, 0.0, 0.0], unit: kg m^2, printed_precision: 5.0e-5, source: "Table 13 (printed to 2 significant digits)"}
  - name: forearm
    mass: {value: 0.7777777777777778, unit: kg, estimated: true, source: "decision: uniform slender rod m = 12*mean(Ixx, Iyy)/L3^2 (parameters.md §4)"}
    com: {value: [0.0242, -0.0136, -0.0433], unit: m, source: "Table 14 moved to the proximal frame (parameters.md §4)"}
    inertia: {value: [0.0021, 0.0021, 0.00001, 0.0, 0.0, 0.0], unit: kg m^2, source: "Table 13"}

# DC gear-motors, values at their output shafts of I*ddphi = k_phi*(u - c_phi*dphi)/R - b*dphi - T*sign(dphi) + M_load
# (a further gear_ratio N to the joint: friction b N^2, T N at the joint; docs/parameters.md §6)
# (eq. 3.18-3.20, 5.1-5.13).
drives:
  P1P2_original:
    k_phi: {value: 0.905, unit: N m/A, source: "Table 4 (text value)"}
    c_phi: {value: 1.18, unit: V s/rad, source: "Table 6"}
    resistance: {value: 0.8, unit: ohm, source: "Table 5"}
    viscous: {value: 0.032, unit: N m s/rad, source: "Table 5"}
    coulomb: {value: 0.47, unit: N m, source: "Table 5"}
    rotor_inertia: {value: 0.4, unit: kg m^2, source: "Fig. 18 first guess"}
    gear_ratio: {value: 1.0, unit: "1", source: "decision: no transmission between drive output and joint"}
  P1P2_refined:
    k_phi: {value: 1.07, unit: N m/A, source: "Table 7"}
    c_phi: {value: 1.18, unit: V s/rad, source: "Table 7"}
    resistance: {value: 0.8, unit: ohm, source: "Table 7"}
    viscous: {value: 0.025, unit: N m s/rad, source: "Table 7"}
    coulomb: {value: 0.38, unit: N m, source: "Table 7"}
    rotor_inertia: {value: 0.45, unit: kg m^2, source: "Table 7 / Fig. 19"}
    gear_ratio: {value: 1.0, unit: "1", source: "decision: no transmission between drive output and joint"}
  P3:
    k_phi: {value: 1.78, unit: N m/A, source: "Table 11"}
    c_phi: {value: 1.473, unit: V s/rad, source: "Table 11"}
    resistance: {value: 12.2, unit: ohm, source: "Table 11"}
    viscous: {value: 0.018, unit: N m s/rad, source: "Table 11"}
    coulomb: {value: 0.278, unit: N m, source: "decision: Table 9 average (Table 11 prints 0.028), parameters.md §6"}
    rotor_inertia: {value: 0.05, unit: kg m^2, source: "Table 11"}
    gear_ratio: {value: 1.0, unit: "1", source: "decision: no transmission between drive output and joint"}

# Joint friction F = B*dq + Qc*sign(dq) (eq. 3.17). The set named `drive` is built from
# each joint's drive (viscous, coulomb) and is the simulated plant's friction (decision,
# parameters.md §5); the Table 18 sets are alternatives for experiments.
friction:
  plant_set: drive
  smooth_sign_width: {value: 0.01, unit: rad/s, source: "decision: sign(v) ~ tanh(v/width) in simulation"}
  sets:
    table18_viscous:
      viscous: {value: [5.1, 1.45, 6.4], unit: N m s/rad, source: "Table 18, viscous only (thesis unit 'Ns')"}
      coulomb: {value: [0.0, 0.0, 0.0], unit: N m, source: "Table 18, viscous only"}
    table18_coulomb_viscous:
      viscous: {value: [2.6, 0.77, 4.16], unit: N m s/rad, source: "Table 18, viscous + Coulomb"}
      coulomb: {value: [1.48, 0.86, 2.3], unit: N m, source: "Table 18, viscous + Coulomb"}

control:
  rate: {value: 1000.0, unit: Hz, source: "decision: 1 kHz control loop"}
  supply_voltage: {value: 24.0, unit: V, source: "decision: +-24 V supply limit (parameters.md §6)"}
  derivative_filter_time_constant: {value: 0.002, unit: s, source: "decision: first-order filter on the D term"}
  feedforward_sign_width: {value: 0.005, unit: rad/s, source: "decision: the feedforward's Coulomb sign is tanh(dq_ref / width), so its voltage ramps through a reversal instead of stepping ~4 V (half the simulated plant's friction width: bench/bench_feedforward.py)"}

# Reference movements: joint poses visited in turn, each segment a quintic from rest to rest.
movements:
  comparison:
    poses: {value: [[0.0, 0.0, 0.0], [-1.9, 0.6, -0.43], [-1.9, 0.4, 0.2], [1.0, -0.1, -0.3]], unit: rad, source: "section 5.4.4: the dynamics comparison movement"}
    segment_duration: {value: 2.0, unit: s, source: "decision: the thesis gives none (parameters.md §7)"}

# Display-only geometry for the URDF's visuals (cylinders and boxes).
visual:
  base_radius: {value: 0.09, unit: m, source: "decision (display only)"}
  base_height: {value: 0.03, unit: m, source: "decision (display only)"}
  column_radius: {value: 0.03, unit: m, source: "decision (display only)"}
  arm_radius: {value: 0.015, unit: m, source: "decision (display only)"}
  joint_radius: {value: 0.025, unit: m, source: "decision (display only)"}
  tool_radius: {value: 0.012, unit: m, source: "decision (display only)"}

# Collision capsules of the moving links, in each link's frame (`tool`: the tool frame at the
# forearm's end, axes as the forearm's): a segment `from`-`to` swept by `radius`. The
# column's post stands beside the arm's plane, so the arms may hang on the column's axis at
# q = 0 (decision, parameters.md §13). The world (table, base, tablet) is worlds/manip3.yaml.
collision:
  - name: post
    link: column
    from: {value: [0.0, -0.065, 0.06], unit: m, source: "decision: the column's post, 65 mm beside the arm's plane (parameters.md §13)"}
    to: {value: [0.0, -0.065, 0.485], unit: m, source: "decision: up to the shoulder's axis (L1)"}
    radius: {value: 0.03, unit: m, source: "decision (parameters.md §13)"}
  - name: shoulder_drive
    link: column
    from: {value: [0.0, -0.065, 0.485], unit: m, source: "decision: drive P2 on the post, along the shoulder's axis"}
    to: {value: [0.0, -0.045, 0.485], unit: m, source: "decision (parameters.md §13)"}
    radius: {value: 0.03, unit: m, source: "decision (parameters.md §13)"}
  - name: upper_arm
    link: upper_arm
    from: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: the shoulder"}
    to: {value: [0.0, 0.0, -0.18], unit: m, source: "= -L2: the elbow"}
    radius: {value: 0.02, unit: m, source: "decision: the arm's tube and its joints (parameters.md §13)"}
  - name: forearm
    link: forearm
    from: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: the elbow"}
    to: {value: [0.0, 0.0, -0.14], unit: m, source: "decision: where the pen holder starts, 40 mm before the tool point"}
    radius: {value: 0.02, unit: m, source: "decision (parameters.md §13)"}
  - name: pen
    link: tool
    from: {value: [0.0, 0.0, 0.04], unit: m, source: "decision: the pen, 40 mm along the forearm"}
    to: {value: [0.0, 0.0, 0.004], unit: m, source: "decision: its tip's ball ends at the tool point"}
    radius: {value: 0.004, unit: m, source: "decision: an 8 mm pen"}
