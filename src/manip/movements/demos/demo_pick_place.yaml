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
description: 'A pick-and-place cycle: from the ready pose above a part beside the tablet, down, grip, up, across the tablet, down, release, up, back to the ready pose.'
via: stop
space: joint
waypoints:
- q: [0.0, 1.4, -2.4]
  duration: 0.0
  dwell: 0.0
- q: [-0.610726, 1.47551, -1.106363]
  duration: 2.5
  dwell: 0.0
  cartesian: [0.2, -0.14, 0.3]
- q: [-0.610726, 1.06474, -0.562237]
  duration: 1.2
  dwell: 0.6
  cartesian: [0.2, -0.14, 0.24]
- q: [-0.610726, 1.47551, -1.106363]
  duration: 1.2
  dwell: 0.0
  cartesian: [0.2, -0.14, 0.3]
- q: [0.610726, 1.47551, -1.106363]
  duration: 2.5
  dwell: 0.0
  cartesian: [0.2, 0.14, 0.3]
- q: [0.610726, 1.06474, -0.562237]
  duration: 1.2
  dwell: 0.6
  cartesian: [0.2, 0.14, 0.24]
- q: [0.610726, 1.47551, -1.106363]
  duration: 1.2
  dwell: 0.0
  cartesian: [0.2, 0.14, 0.3]
- q: [0.0, 1.4, -2.4]
  duration: 2.5
  dwell: 0.0
