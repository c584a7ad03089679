# Paper section 5.2, holes: a rod pushed through a thin plate whose four corners are held: the
# plate folds, then the rod goes through. Nearly fluid clay: drier clay stretches the plate into
# a cone that tears in many places. (The first scene of examples/paper_holes.py.)
version: 1
name: hole_plate
clay:
  shapes:
    - add_box: {min_corner: [-16.5, -16.5, -1.5], max_corner: [16.5, 16.5, 1.5]}
scene:
  fluidity: 0.1
  fixed_boxes:
    - {min_corner: [-17, -17, -2], max_corner: [-12, -12, 2]}
    - {min_corner: [-17, 12, -2], max_corner: [-12, 17, 2]}
    - {min_corner: [12, -17, -2], max_corner: [17, -12, 2]}
    - {min_corner: [12, 12, -2], max_corner: [17, 17, 2]}
  tools:
    - {name: rod, capsule: {a: [0, 0, 3.5], b: [0, 0, 20], radius: 3.5}, position: [0, 0, 2.0]}
actions:
  - picture: &top {path: "{name}_pz_{step:03d}.png", direction: [0.25, -0.45, 1.0], width: 480, height: 360}
  - picture: &side {path: "{name}_my_{step:03d}.png", direction: [0.35, -1.0, 0.45], width: 480, height: 360}
  - move: {tool: rod, by: [0, 0, -5], steps: 20}
  - picture: *side
  - move: {tool: rod, by: [0, 0, -5], steps: 20}
  - picture: *side
  - move: {tool: rod, by: [0, 0, -5], steps: 20}
  - picture: *side
  - move: {tool: rod, to: [0, 0, -18.0], steps: 20}
  - picture: *top
  - picture: *side
outputs:
  vdb: hole_plate.vdb
  meshes: [hole_plate.glb, hole_plate.obj]
