# cart_pendulum: the Feedback Instruments Digital Pendulum 33-936 (pendulum on a cart on a
# 1 m rail), from its manual (33-935/936-1V60). The physically consistent set of fact sheet
# 000 §6 (b): the load sits at l_co = 0.344 m, which makes eq. 3.4 give the measured period
# 1.16 s. The manual's own set (Figure 3-11 as printed, whose J_p is twice what its period
# implies) is cart_pendulum_vendor.yaml. Angles: the pendulum 0 hanging down, pi upright;
# the manual's x2 (counter-clockwise from upright, §3.2) is theta - pi (docs/plants.md).
#
# Units and their plausible ranges are those of the arm's file plus N, N s/m, m/s, u (the PWM
# command), N m/u and 1/s (manip.plants.params.UNITS).

schema_version: 1
name: cart_pendulum
kind: cart_pendulum
description: "Feedback 33-936 pendulum on a cart, physically consistent set"
document: "Feedback Instruments, Digital Pendulum Control Experiments 33-935/936, manual 1V60"

gravity: {value: 9.81, unit: m/s^2, source: "sheet 000 §2: the table's values fit g = 9.81 only"}
rate: {value: 1000.0, unit: Hz, source: "sheet 000 §1: encoder and DAC blocks at Ts = 0.001 s, L800, L828, L870"}

links:
  - name: cart
    mass: {value: 1.12, unit: kg, source: "sheet 000 §2: m_c with the pendulum positioners, Fig. 3-11 L567"}
    com: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: at the pivot (a point-mass cart, as eq. 3.1)"}
    inertia: {value: [0.00117, 0.00117, 0.00187, 0.0, 0.0, 0.0], unit: kg m^2, source: "decision: a 100 x 100 x 50 mm block (no effect on a cart that only slides)"}
  - name: pendulum
    mass: {value: 0.12, unit: kg, source: "sheet 000 §2: m_pw + m_ps = 0.095 + 0.025, Fig. 3-11 L569-570"}
    com: {value: [0.0, 0.0, -0.3030578135], unit: m, source: "derived: stick and load COMs (l_po, l_co) weighed by mass, document_model"}
    inertia: {value: [0.0011386708, 0.0011386708, 1.945e-05, 0.0, 0.0, 0.0], unit: kg m^2, source: "derived: eq. 3.4 about the COM with l_co = 0.344 (sheet 000 §6 b); along the stick: the two cylinders' m r^2 / 2"}

joints:
  - name: cart
    type: prismatic
    parent: world
    origin: {value: [0.0, 0.0, 0.15], unit: m, source: "decision: rail height (display only)"}
    axis: [1.0, 0.0, 0.0]
    actuated: true
    limits: {value: [-0.45, 0.45], unit: m, source: "decision: the 1 m rail (Fig. 3-11 L571) less 50 mm for the cart and the limit switches (L156)"}
    velocity_limit: {value: 3.0, unit: m/s, source: "decision"}
    friction:
      viscous: {value: 0.0, unit: N s/m, source: "sheet 000 §6: viscous part unknown, start at 0"}
      coulomb: {value: 2.53165, unit: N, source: "sheet 000 §2: F_C, Fig. 3-11 L581 (unit N there, kg/s in Table 1)"}
      static: {value: 2.28133, unit: N, source: "sheet 000 §2: F_S, Fig. 3-11 L580 (below F_C, as printed)"}
      stick_speed: {value: 0.00793711, unit: m/s, source: "sheet 000 §2: |DZcv|, L584 (negative in the table)"}
    sensor:
      kind: linear_encoder
      step: {value: 0.0001, unit: m, source: "decision: the cart encoder's scale is not stated (L808); 0.1 mm (sheet 000 §6)"}
  - name: pendulum
    type: revolute
    parent: cart
    origin: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: the pivot on the cart"}
    axis: [0.0, -1.0, 0.0]
    actuated: false
    velocity_limit: {value: 30.0, unit: rad/s, source: "decision"}
    friction:
      viscous: {value: 0.000107443, unit: N m s/rad, source: "sheet 000 §2: f_p, Fig. 3-11 L586 (DZpv ignored, sheet 000 §6)"}
    sensor:
      kind: encoder
      resolution: {value: 2048, unit: counts/rev, source: "sheet 000 §1: 2048 counts/rev, L830-837"}

input:
  kind: force
  joint: cart
  limit: {value: 17.463, unit: N, source: "sheet 000 §1: M, eq. 3.3, L280, L582"}
  dead_zone: {value: 1.37918, unit: N, source: "sheet 000 §2: DZu, L583, L615"}

document_model:
  m_c: {value: 1.12, unit: kg, source: "Fig. 3-11 L567"}
  m_p: {value: 0.12, unit: kg, source: "Fig. 3-11 L569-570"}
  J: {value: 0.0135735, unit: kg m^2, source: "Fig. 3-11 L589, eq. 3.10"}
  l: {value: 0.0167903, unit: m, source: "Fig. 3-11 L590"}
  J_p: {value: 0.0139231, unit: kg m^2, source: "Fig. 3-11 L588"}
  f_p: {value: 0.000107443, unit: N m s/rad, source: "Fig. 3-11 L586"}
  period: {value: 1.16, unit: s, source: "Fig. 3-11 L587 (measured)"}
  stick_mass: {value: 0.025, unit: kg, source: "Fig. 3-11 L570: m_ps"}
  stick_length: {value: 0.402, unit: m, source: "Fig. 3-11 L572: l_p"}
  stick_com: {value: 0.146, unit: m, source: "Fig. 3-11 L573: l_po"}
  stick_radius: {value: 0.006, unit: m, source: "Fig. 3-11 L578: r_p"}
  load_mass: {value: 0.095, unit: kg, source: "Fig. 3-11 L569: m_pw"}
  load_length: {value: 0.041, unit: m, source: "Fig. 3-11 L574: l_c"}
  load_radius: {value: 0.02, unit: m, source: "Fig. 3-11 L577: r_c"}
  load_com: {value: 0.3443888171, unit: m, source: "decision: l_co (unreadable, L575) solved from T = 1.16 s with eq. 3.4 (sheet 000 §6 b)"}
  length_control: {value: 0.3, unit: m, source: "decision: the 'length' of the length control is not given (L1237); 0.3 m leaves room to stop before the 0.45 m travel"}
