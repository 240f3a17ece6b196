# An example movement file (the library's format): the arm raises its forearm and nods
# twice, stopping at every waypoint. Angles in rad, times in s (see examples/README.md).
schema_version: 1
name: nod
robot: manip3
joints: [column, shoulder, elbow]
units:
  angle: rad
  time: s
  length: m
created: '2026-12-15T00:00:00+00:00'
taught: waypoints
description: 'Turns to the side (away from the tablet), raises the forearm, nods twice and comes back.'
via: stop
space: joint
waypoints:
- q: [0.0, 0.0, 0.0]
  duration: 0.0
  dwell: 0.0
- q: [1.57, 0.6, 0.8]
  duration: 1.5
  dwell: 0.3
- q: [1.57, 0.6, 0.4]
  duration: 0.6
  dwell: 0.0
- q: [1.57, 0.6, 0.8]
  duration: 0.6
  dwell: 0.0
- q: [1.57, 0.6, 0.4]
  duration: 0.6
  dwell: 0.0
- q: [0.0, 0.0, 0.0]
  duration: 1.5
  dwell: 0.0
