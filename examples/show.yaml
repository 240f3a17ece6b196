# A short show of the three shipped demos (manip play --script examples/show.yaml).
# The format is described in examples/README.md.
schema_version: 1
steps:
  - play: demo_square        # draw the square on the tablet plane
  - wait: 1.0                # hold the pose for a second
  - repeat: 2
    steps:
      - play: demo_wave
        speed: 1.5           # half again as fast (time scaling, 0.05 .. 5)
  - play: demo_pick_place
    feedforward: dynamic     # beside the PID: the model's inverse dynamics (the default; none: the PID alone)
