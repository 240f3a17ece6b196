# A movement file next to the script, played by path (manip play --script examples/nod.yaml).
# A relative path is read from the script's folder; a bare name comes from the library.
schema_version: 1
steps:
  - play: movements/nod.yaml
  - wait: 0.5
  - play: movements/nod.yaml
    speed: 0.5               # the second time at half speed
