# ecp_505_plant2: the ECP Model 505 inverted pendulum, "Plant #2" of the EE 468 handout (Cal State LA,
# after ECP's manual; seed 002, summary 002): a vertical pendulum rod on a pivot carrying, at
# l_o from it, a horizontal sliding rod driven by a belt; both "donut" weights on the sliding
# rod, both balance weights on the pendulum, l_t = 7.0 cm (L360): its centre of gravity above
# the pivot (footnote 19). Plant #1 is ecp_505.yaml; the two differ in l_t alone. Not a cart-pole: the input
# moves a rod the pendulum carries. Angles: the pendulum 0 hanging down, pi upright; the
# handout's theta (0 upright, eq. 7.1-7) is the pendulum's angle - pi (docs/plants.md).
#
# The handout neglects friction (eq. 7.1-1, footnote 13): the file's is zero. The balance
# weight's distance l_w2 = -(t + l_t + l_b/2) (eq. 7.1-3) needs t and l_b of the lost
# Fig. 7.3-1: t + l_b/2 = 0.041 m is a decision, the middle of what footnote 19 allows (Plant
# #1's centre of gravity below the pivot, Plant #2's above: 0.026 < t + l_b/2 < 0.056 m).

schema_version: 1
name: ecp_505_plant2
kind: ecp_505
description: "ECP Model 505 inverted pendulum, Plant #2 (l_t = 7 cm, both weights on both rods)"
document: "K. Rad, H. Boussalis, EE 468 Control System Laboratory, Cal State LA: Experiment 7 (after ECP's Model 505 manual)"

gravity: {value: 9.81, unit: m/s^2, source: "decision: the handout writes g without a value"}
rate: {value: 226.2443438914027, unit: Hz, source: "L368-370: T_s = 0.00442 s (1 / 4420 us: the device ticks in whole microseconds)"}

links:
  - name: pendulum
    mass: {value: 1.785, unit: kg, source: "derived: m_2 = m_2o + m_w2 = 0.785 + 1.000 (Table 7.1-1, L358; eq. 7.1-2)"}
    com: {value: [0.0, 0.0, 0.0309607843], unit: m, source: "derived: -l_c along the rod (below the pivot upright), l_c = (m_w2 l_w2 + m_2o l_co) / m_2 = -0.0309608 m (eq. 7.2-13, L360) with l_w2 = -0.111 m"}
    inertia: {value: [0.0344999523, 0.0344999523, 0.0001, 0.0, 0.0, 0.0], unit: kg m^2, source: "derived: about its c.g., J_2 = J* - J_1 - m_2 l_c^2 with J* = J_o* + m_w2 l_w2^2 = 0.036921 (eqs. 7.1-4, 7.1-17, 7.2-5); about the rod's own axis: decision, 1e-4 (planar motion)"}
  - name: sliding_rod
    mass: {value: 0.213, unit: kg, source: "derived: m_1 = m_1o + m_w1 = 0.103 + 0.110 (Table 7.1-1, L358; eq. 7.1-1)"}
    com: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: on the slide's axis, where eq. 7.1-2 puts it (l_m1 = l_o u2 + x u1)"}
    inertia: {value: [1.0e-06, 0.00071, 0.00071, 0.0, 0.0, 0.0], unit: kg m^2, source: "decision: J_1 of a uniform 0.2 m rod (m_1 L^2 / 12); only J_1 + J_2 enters the dynamics (eq. 7.1-6), and J_2 above takes the rest of J*"}

joints:
  - name: pendulum
    type: revolute
    parent: world
    origin: {value: [0.0, 0.0, 0.5], unit: m, source: "decision: pivot height (display only)"}
    axis: [0.0, 1.0, 0.0]
    actuated: false
    limits: {value: [2.6415926536, 3.6415926536], unit: rad, source: "L340 footnote 14: the mechanism precludes the hanging position; decision: its stops 0.5 rad either side of upright"}
    velocity_limit: {value: 20.0, unit: rad/s, source: "decision"}
    friction:
      viscous: {value: 0.0, unit: N m s/rad, source: "L340 footnote 13: friction neglected (ball bearings, eq. 7.1-1)"}
    sensor:
      kind: encoder
      resolution: {value: 16000, unit: counts/rev, source: "Table 7.1-2, L364: k_a = 2546 increments/rad, encoder 1 at 16000 counts/rev"}
  - name: sliding_rod
    type: prismatic
    parent: pendulum
    origin: {value: [0.0, 0.0, -0.33], unit: m, source: "Table 7.1-1, L358: l_o = 0.330 m from the pivot to the sliding rod's T-section"}
    axis: [-1.0, 0.0, 0.0]
    actuated: true
    limits: {value: [-0.1, 0.1], unit: m, source: "decision: the sliding rod's travel is not given (the limit switches of §7.3.1); +-0.1 m"}
    velocity_limit: {value: 2.0, unit: m/s, source: "decision"}
    friction:
      viscous: {value: 0.0, unit: N s/m, source: "L340 footnote 13: belt, bearing and brush friction neglected"}
      coulomb: {value: 0.0, unit: N, source: "L340 footnote 13"}
    sensor:
      kind: linear_encoder
      step: {value: 1.99203187e-05, unit: m, source: "Table 7.1-2, L364: k_x = 50200 increments/m (encoder 2)"}

input:
  kind: force
  joint: sliding_rod
  limit: {value: 42.5971, unit: N, source: "decision: the DAC's 16-bit range (32767 increments) times k_f = 0.0013 N/increment (Table 7.1-2, L364)"}
  dead_zone: {value: 0.0, unit: N, source: "L340 footnote 13: not modelled"}

document_model:
  l_o: {value: 0.330, unit: m, source: "Table 7.1-1, L358"}
  m_1o: {value: 0.103, unit: kg, source: "Table 7.1-1, L358"}
  m_w1: {value: 0.110, unit: kg, source: "Table 7.1-1, L358: both donut weights"}
  m_w2: {value: 1.000, unit: kg, source: "Table 7.1-1, L358: both balance weights"}
  m_2o: {value: 0.785, unit: kg, source: "Table 7.1-1, L358"}
  l_co: {value: 0.071, unit: m, source: "Table 7.1-1, L358"}
  J_o_star: {value: 0.0246, unit: kg m^2, source: "Table 7.1-1, L358: J_oe - m_1 l_o^2 at m_w2 = 0"}
  l_t: {value: 0.070, unit: m, source: "L360: Plant #2"}
  t_plus_half_l_b: {value: 0.041, unit: m, source: "decision: t + l_b/2 of Fig. 7.3-1 (lost), the middle of 0.026-0.056 m, where footnote 19 puts Plant #1's c.g. below the pivot and Plant #2's above (L362)"}
  k_f: {value: 0.0013, unit: N, source: "Table 7.1-2, L364: N per DAC increment"}
  period_hanging: {value: 1.25, unit: s, source: "L370: 'approximately 1.25 seconds', balance weights off (step 1 of §7.3.2)"}
