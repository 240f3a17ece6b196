# two_wheeled_cartpole: Hellman & Sunnerman's two-wheeled self-balancing robot (KTH 2015) as
# the thesis modelled it: a cart-pole. A horizontal force u drives a cart (the motors and
# wheels) on a frictionless floor with viscous f; the body is a pendulum on it. No rolling, no
# wheel or rotor inertia, no reaction torque on the body (fact sheet 003 §1). It reproduces the
# thesis's eq. 4.1 to its printed digits (with g = 9.8). two_wheeled.yaml is the physical robot.
# Angles: the body 0 hanging down, pi upright (the thesis's theta; psi = theta - pi).
#
# Units and their plausible ranges are those of the arm's file plus N, N s/m, m/s, u (the PWM
# command), N m/u and 1/s (manip.plants.params.UNITS).

schema_version: 1
name: two_wheeled_cartpole
kind: two_wheeled
description: "Two-wheeled balancing robot as the thesis's cart-pole (Hellman & Sunnerman 2015)"
document: "Hellman and Sunnerman, Two-Wheeled Self-Balancing Robot, KTH bachelor thesis 2015"

gravity: {value: 9.8, unit: m/s^2, source: "sheet 003 §2: 9.8 reproduces eq. 4.1 (A23 = 3.363, A43 = 30.47)"}
rate: {value: 100.0, unit: Hz, source: "decision: the loop time is not given (sheet 003 §6: assume 100 Hz)"}

links:
  - name: cart
    mass: {value: 0.558, unit: kg, source: "sheet 003 §2: m_cart, Table 4.1 L489"}
    com: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: on the axle"}
    inertia: {value: [0.0005, 0.0005, 0.0005, 0.0, 0.0, 0.0], unit: kg m^2, source: "decision: the cart only slides (no effect)"}
  - name: body
    mass: {value: 1.267, unit: kg, source: "sheet 003 §2: m_pend, Table 4.1 L490"}
    com: {value: [0.0, 0.0, -0.159], unit: m, source: "sheet 003 §2: l, Table 4.1 L492 (0 hanging down)"}
    inertia: {value: [0.03, 0.055, 0.03, 0.0, 0.0, 0.0], unit: kg m^2, source: "sheet 003 §2: I_pend = 0.055 about the COM (as the thesis uses it, eq. A.4) for pitch; decision: the other two (planar motion)"}

joints:
  - name: x
    type: prismatic
    parent: world
    origin: {value: [0.0, 0.0, 0.0587], unit: m, source: "derived: the axle at the wheel radius (sheet 003 §2)"}
    axis: [1.0, 0.0, 0.0]
    actuated: true
    limits: {value: [-5.0, 5.0], unit: m, source: "decision: the lab floor"}
    velocity_limit: {value: 1.33, unit: m/s, source: "derived: 216 rpm no-load (Table 3.1 L368) at r = 0.0587 m"}
    friction:
      viscous: {value: 0.01, unit: N s/m, source: "sheet 003 §2: f, back-calculated from eq. 4.1 (copied from ref. [12])"}
    sensor:
      kind: linear_encoder
      step: {value: 0.00102451, unit: m, source: "derived: 360 counts per wheel turn (L379) at r = 0.0587 m"}
  - name: pitch
    type: revolute
    parent: cart
    origin: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: the body turns about the axle"}
    axis: [0.0, -1.0, 0.0]
    actuated: false
    limits: {value: [1.9416, 4.3416], unit: rad, source: "decision: the body lies on the floor beyond 1.2 rad of tilt"}
    velocity_limit: {value: 20.0, unit: rad/s, source: "decision"}
    friction:
      viscous: {value: 0.0, unit: N m s/rad, source: "sheet 003 §1: the thesis's model has none"}
    sensor:
      kind: imu
      noise: {value: 0.0005236, unit: rad, source: "sheet 003 §1: static noise about 0.03 deg, App. C L354"}
      delay: {value: 0.005, unit: s, source: "sheet 003 §1: about 5 ms, L857-859"}

input:
  kind: force
  joint: x
  limit: {value: 22.0, unit: N, source: "sheet 003 §1: +-22 N at 12 V, eq. 3.7, L413"}

document_model:
  A22: {value: -0.007, unit: "1/s", source: "eq. 4.1 L496"}
  A23: {value: 3.363, unit: m/s^2, source: "eq. 4.1 L496 (per rad)"}
  A42: {value: -0.017, unit: "1/s", source: "eq. 4.1 L496 (per m)"}
  A43: {value: 30.47, unit: "1/s", source: "eq. 4.1 L496 (1/s^2)"}
  B2: {value: 0.736, unit: "1/s", source: "eq. 4.1 L496 (m/s^2 per N)"}
  B4: {value: 1.704, unit: "1/s", source: "eq. 4.1 L496 (rad/s^2 per N, printed 1,704)"}
  pid_kp: {value: 24.0, unit: "1", source: "L525: K_p (units not stated; N/rad on the model)"}
  pid_ki: {value: 8.0, unit: "1", source: "L525: K_i"}
  pid_kd: {value: 15.0, unit: "1", source: "L525: K_d"}
  settling_simulated: {value: 12.0, unit: s, source: "L518-527: the model's settling with the PID"}
  settling_robot: {value: 2.2, unit: s, source: "Fig. 4.1, L518-527: the robot's settling"}
  largest_impulse_tilt: {value: 0.1396, unit: rad, source: "L576, L584: 8 deg, the largest impulse recovered"}
  lqr_step: {value: 0.2, unit: rad, source: "Fig. 6.1 L611-615: the LQR's initial tilt"}
  lqr_settling: {value: 2.0, unit: s, source: "Fig. 6.1 L611-615: about 2 s"}
  lqr_cart_offset: {value: 0.005, unit: m, source: "Fig. 6.1 L611-615: the cart settles about 5 mm away"}
  force_per_volt: {value: 1.9, unit: "1", source: "eq. 3.7 L413: u = 1.9 U_A (N per V)"}
