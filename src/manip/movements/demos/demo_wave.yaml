# A demo movement shipped with manip (read-only in the library; duplicate it to change it).
schema_version: 1
name: demo_wave
robot: manip3
joints: [column, shoulder, elbow]
units:
  angle: rad
  time: s
  length: m
created: '2026-12-12T00:00:00+00:00'
taught: demo
description: 'From the ready pose, turns away from the tablet, raises the forearm and waves: the column turns and the elbow swings, passing through the via points.'
via: pass
space: joint
waypoints:
- q: [0.0, 1.4, -2.4]
  duration: 0.0
  dwell: 0.0
- q: [2.2, 1.2, 0.6]
  duration: 3.0
  dwell: 0.0
- q: [2.6, 1.2, 1.1]
  duration: 1.0
  dwell: 0.0
- q: [1.8, 1.2, 0.3]
  duration: 1.2
  dwell: 0.0
- q: [2.6, 1.2, 1.1]
  duration: 1.2
  dwell: 0.0
- q: [1.8, 1.2, 0.3]
  duration: 1.2
  dwell: 0.0
- q: [2.2, 1.2, 0.6]
  duration: 1.0
  dwell: 0.0
- q: [0.0, 1.4, -2.4]
  duration: 3.0
  dwell: 0.0
