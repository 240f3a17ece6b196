# A demo movement shipped with manip (read-only in the library; duplicate it to change it).
schema_version: 1
name: demo_pick_place
robot: manip3
joints: [column, shoulder, elbow]
units:
  angle: rad
  time: s
  length: m
created: '2026-12-12T00:00:00+00:00'
taught: demo
description: 'A pick-and-place cycle: above the part, down, grip, up, across, down, release, up, home.'
via: stop
space: joint
waypoints:
- q: [0.0, 1.4, -2.4]
  duration: 0.0
  dwell: 0.0
- q: [-0.426627, 1.480911, -1.12697]
  duration: 2.5
  dwell: 0.0
  cartesian: [0.22, -0.1, 0.3]
- q: [-0.426627, 1.076574, -0.596074]
  duration: 1.2
  dwell: 0.6
  cartesian: [0.22, -0.1, 0.24]
- q: [-0.426627, 1.480911, -1.12697]
  duration: 1.2
  dwell: 0.0
  cartesian: [0.22, -0.1, 0.3]
- q: [0.54042, 1.497374, -1.194294]
  duration: 2.5
  dwell: 0.0
  cartesian: [0.2, 0.12, 0.3]
- q: [0.54042, 1.110051, -0.698484]
  duration: 1.2
  dwell: 0.6
  cartesian: [0.2, 0.12, 0.24]
- q: [0.54042, 1.497374, -1.194294]
  duration: 1.2
  dwell: 0.0
  cartesian: [0.2, 0.12, 0.3]
- q: [0.0, 1.4, -2.4]
  duration: 2.5
  dwell: 0.0
