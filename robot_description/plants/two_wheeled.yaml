# two_wheeled: Hellman & Sunnerman's two-wheeled self-balancing robot (KTH 2015) as a physical
# planar wheeled inverted pendulum. Axle position x, body pitch and the wheels' angle relative
# to the body, tied by rolling without slip; two EMG30 motors (lumped) act between the body and
# the wheels, so the body feels the reaction (fact sheet 003 §6); the input is the PWM duty of
# a 12 V supply. The wheels' and rotors' inertia, the wheel's Coulomb friction and the PWM
# resolution are decisions (the thesis gives none). two_wheeled_cartpole.yaml is the thesis's
# own model; the body and the split of the masses are the same (a test holds that).
#
# Units and their plausible ranges are those of the arm's file plus N, N s/m, m/s, u (the PWM
# command), N m/u and 1/s (manip.plants.params.UNITS).

schema_version: 1
name: two_wheeled
kind: two_wheeled
description: "Two-wheeled balancing robot, physical model with rolling (Hellman & Sunnerman 2015)"
document: "Hellman and Sunnerman, Two-Wheeled Self-Balancing Robot, KTH bachelor thesis 2015"

gravity: {value: 9.8, unit: m/s^2, source: "sheet 003 §2: 9.8 reproduces eq. 4.1"}
rate: {value: 100.0, unit: Hz, source: "decision: the loop time is not given (sheet 003 §6: assume 100 Hz)"}

links:
  - name: cart
    mass: {value: 0.498, unit: kg, source: "derived: m_cart (Table 4.1 L489) less the wheels"}
    com: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: the motors on the axle"}
    inertia: {value: [0.0005, 0.0005, 0.0005, 0.0, 0.0, 0.0], unit: kg m^2, source: "decision: the cart only slides (no effect)"}
  - name: body
    mass: {value: 1.267, unit: kg, source: "sheet 003 §2: m_pend, Table 4.1 L490"}
    com: {value: [0.0, 0.0, -0.159], unit: m, source: "sheet 003 §2: l, Table 4.1 L492 (0 hanging down)"}
    inertia: {value: [0.03, 0.055, 0.03, 0.0, 0.0, 0.0], unit: kg m^2, source: "sheet 003 §2: I_pend = 0.055 about the COM for pitch (sheet 003 §6: 0.023-0.055); decision: the other two"}
  - name: wheels
    mass: {value: 0.06, unit: kg, source: "decision: two 30 g wheels (not given)"}
    com: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: on the axle"}
    inertia: {value: [5.16807e-05, 0.000103361, 5.16807e-05, 0.0, 0.0, 0.0], unit: kg m^2, source: "derived: two thin discs of r = 0.0587 m"}

joints:
  - name: x
    type: prismatic
    parent: world
    origin: {value: [0.0, 0.0, 0.0587], unit: m, source: "derived: the axle at the wheel radius"}
    axis: [1.0, 0.0, 0.0]
    actuated: false
    limits: {value: [-5.0, 5.0], unit: m, source: "decision: the lab floor"}
    velocity_limit: {value: 1.33, unit: m/s, source: "derived: 216 rpm no-load (Table 3.1 L368) at r = 0.0587 m"}
    friction:
      viscous: {value: 0.0, unit: N s/m, source: "decision: the floor takes no power; the thesis's f is at the wheels"}
  - name: pitch
    type: revolute
    parent: cart
    origin: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: the body turns about the axle"}
    axis: [0.0, -1.0, 0.0]
    actuated: false
    limits: {value: [1.9416, 4.3416], unit: rad, source: "decision: the body lies on the floor beyond 1.2 rad of tilt"}
    velocity_limit: {value: 20.0, unit: rad/s, source: "decision"}
    friction:
      viscous: {value: 0.0, unit: N m s/rad, source: "decision: the wheels' friction is on their joint"}
    sensor:
      kind: imu
      noise: {value: 0.0005236, unit: rad, source: "sheet 003 §1: static noise about 0.03 deg, App. C L354"}
      delay: {value: 0.005, unit: s, source: "sheet 003 §1: about 5 ms, L857-859"}
  - name: wheel
    type: revolute
    parent: body
    origin: {value: [0.0, 0.0, 0.0], unit: m, source: "decision: on the axle"}
    axis: [0.0, -1.0, 0.0]
    actuated: true
    velocity_limit: {value: 22.62, unit: rad/s, source: "sheet 003 §2: 216 rpm no-load, Table 3.1 L368"}
    armature: {value: 0.0018, unit: kg m^2, source: "decision: two rotors of 1e-6 kg m^2 behind the 30:1 gear (x 900; not given)"}
    friction:
      viscous: {value: 3.44569e-05, unit: N m s/rad, source: "derived: the thesis's f = 0.01 N s/m at the wheel, f r^2"}
      coulomb: {value: 0.02, unit: N m, source: "decision: gearbox Coulomb friction, both motors (sheet 003 §6 names it, gives none)"}
      static: {value: 0.03, unit: N m, source: "decision"}
      stick_speed: {value: 0.05, unit: rad/s, source: "decision: Karnopp band"}
    sensor:
      kind: encoder
      resolution: {value: 360, unit: counts/rev, source: "sheet 003 §1: EMG30 Hall encoder, 360 per output turn, L379"}

rolling:
  wheel: wheel
  along: x
  body: pitch
  radius: {value: 0.0587, unit: m, source: "sheet 003 §2: implied by 1.9 N/V, r = 2 K / (R_A 1.9)"}

input:
  kind: pwm
  joint: wheel
  gain: {value: 1.338352941, unit: N m/u, source: "derived: 2 K2Phi 12 V / R_A = 2 x 0.474 x 12 / 8.5 (L397-399) per unit duty"}
  back_emf: {value: 0.05286494, unit: N m s/rad, source: "derived: 2 K2Phi^2 / R_A, the motors' back-EMF (sheet 003 §6)"}
  limit: {value: 1.0, unit: u, source: "decision: duty -1..1 of the 12 V supply"}
  step: {value: 0.003921569, unit: u, source: "decision: 8-bit PWM (sheet 003 §6)"}

document_model:
  force_per_volt: {value: 1.9, unit: "1", source: "eq. 3.7 L413: u = 1.9 U_A (N per V), the PID's output to the motors"}
  supply: {value: 12.0, unit: V, source: "Table 3.1 L364: rated voltage"}
  pid_kp: {value: 24.0, unit: "1", source: "L525: K_p (units not stated)"}
  pid_ki: {value: 8.0, unit: "1", source: "L525: K_i"}
  pid_kd: {value: 15.0, unit: "1", source: "L525: K_d"}
  settling_robot: {value: 2.2, unit: s, source: "Fig. 4.1, L518-527: the robot's settling"}
  largest_impulse_tilt: {value: 0.1396, unit: rad, source: "L576, L584: 8 deg, the largest impulse recovered"}
