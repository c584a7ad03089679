# Paper section 5.3, folds: a finger moved along a sphere of clay fixed at its centre, then into
# it, pushes up folds ahead of it. (The first scene of examples/paper_folds_prints.py.)
version: 1
name: folds
clay:
  shapes:
    - add_sphere: {center: [0, 0, 0], radius: 12.0}
scene:
  fixed_boxes:
    - {min_corner: [-3, -3, -3], max_corner: [3, 3, 3]}
  tools:
    - {name: finger, sphere: {radius: 4.0}, position: [-18.0, 0, 8.0]}
actions:
  - picture: &top {path: "{name}_pz_{step:03d}.png", direction: [0.25, -0.45, 1.0], width: 480, height: 360}
  - picture: &side {path: "{name}_my_{step:03d}.png", direction: [0.35, -1.0, 0.45], width: 480, height: 360}
  - move: {tool: finger, by: [5.0, 0, -0.6], steps: 20}   # along the surface, into it: to (2, 0, 5.6) in 80 steps
  - picture: *top
  - move: {tool: finger, by: [5.0, 0, -0.6], steps: 20}
  - picture: *top
  - move: {tool: finger, by: [5.0, 0, -0.6], steps: 20}
  - picture: *top
  - move: {tool: finger, to: [2.0, 0, 5.6], steps: 20}
  - picture: *top
  - picture: *side
outputs:
  vdb: folds.vdb
  meshes: [folds.glb, folds.obj]
