# manip3's world: what stands around the arm (docs/parameters.md §13). World coordinates:
# z up, origin on the column's axis at table height (parameters.md §3). Every number is a
# {value, unit, source} like the parameter file's. Your own world replaces this one:
# copy it to ~/.config/manip/worlds/manip3.yaml (or set MANIP_WORLD to a file) and add
# your fixtures: a box, a vertical cylinder, a sphere or a plane (see manip.model.world).
schema_version: 1
robot: manip3
margin: {value: 0.010, unit: m, source: "decision: every body keeps 10 mm from every other (parameters.md §13)"}
ready: {value: [0.0, 1.4, -2.4], unit: rad, source: "decision: upper arm out, forearm folded back, the tool 0.36 m high by the column: clear of everything, and reached from the hanging pose without passing under the tablet (parameters.md §13)"}
objects:
  - name: table
    plane:
      point: {value: [0.0, 0.0, 0.0], unit: m, source: "parameters.md §3: the origin at table height"}
      normal: {value: [0.0, 0.0, 1.0], unit: "1", source: "the table's top faces up"}
  - name: base
    touching: [column]
    cylinder:
      center: {value: [0.0, 0.0], unit: m, source: "on the column's axis"}
      radius: {value: 0.09, unit: m, source: "decision: the base and the column's turntable (parameters.md §13)"}
      bottom: {value: 0.0, unit: m, source: "on the table"}
      top: {value: 0.06, unit: m, source: "decision: base 30 mm, turntable 30 mm"}
  - name: tablet
    drawing_surface:
      depth: {value: 0.003, unit: m, source: "decision: the pen gives 3 mm (parameters.md §13)"}
    box:
      center: {value: [0.21, 0.0, 0.26], unit: m, source: "decision: under demo_square, its top at z = 0.27 m"}
      size: {value: [0.14, 0.14, 0.02], unit: m, source: "decision: a 140 mm tablet, 20 mm thick, held from its far edge (parameters.md §13)"}
