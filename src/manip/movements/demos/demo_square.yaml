# A demo movement shipped with manip (read-only in the library; duplicate it to change it).
schema_version: 1
name: demo_square
robot: manip3
joints: [column, shoulder, elbow]
units:
  angle: rad
  time: s
  length: m
created: '2026-12-12T00:00:00+00:00'
taught: demo
description: Lowers the pen onto the tablet (z = 0.27 m), draws an 8 cm square with straight tool lines, as the thesis's drawing task, and lifts it.
via: stop
space: cartesian
waypoints:
- q: [-0.231091, 1.542584, -1.571954]
  duration: 0.0
  dwell: 0.3
  cartesian: [0.17, -0.04, 0.3]
- q: [-0.231091, 1.375047, -1.385714]
  duration: 1.0
  dwell: 0.5
  cartesian: [0.17, -0.04, 0.27]
- q: [0.231091, 1.375047, -1.385714]
  duration: 2.0
  dwell: 0.3
  cartesian: [0.17, 0.04, 0.27]
- q: [0.158655, 1.262681, -0.791827]
  duration: 2.0
  dwell: 0.3
  cartesian: [0.25, 0.04, 0.27]
- q: [-0.158655, 1.262681, -0.791827]
  duration: 2.0
  dwell: 0.3
  cartesian: [0.25, -0.04, 0.27]
- q: [-0.231091, 1.375047, -1.385714]
  duration: 2.0
  dwell: 0.5
  cartesian: [0.17, -0.04, 0.27]
- q: [-0.231091, 1.542584, -1.571954]
  duration: 1.0
  dwell: 0.0
  cartesian: [0.17, -0.04, 0.3]
