# Paper section 5.2, holes: a rod pushed through a thick block of fluid clay held at two sides;
# the matter it pushes leaves a bump where the rod exits. (The second scene of examples/paper_holes.py.)
version: 1
name: hole_block
clay:
  shapes:
    - add_box: {min_corner: [-12.5, -12.5, -6.5], max_corner: [12.5, 12.5, 6.5]}
scene:
  fluidity: 0.2
  fixed_boxes:
    - {min_corner: [-13, -13, -7], max_corner: [-10, 13, 7]}
    - {min_corner: [10, -13, -7], max_corner: [13, 13, 7]}
  tools:
    - {name: rod, cylinder: {a: [0, 0, 0], b: [0, 0, 24], radius: 3.0}, position: [0, 0, 7.5]}
actions:
  - picture: &under {path: "{name}_mz_{step:03d}.png", direction: [0.25, 0.45, -1.0], width: 480, height: 360}
  - picture: &side {path: "{name}_my_{step:03d}.png", direction: [0.35, -1.0, 0.45], width: 480, height: 360}
  - move: {tool: rod, by: [0, 0, -4.5], steps: 18}
  - picture: *side
  - move: {tool: rod, by: [0, 0, -4.5], steps: 18}
  - picture: *side
  - move: {tool: rod, by: [0, 0, -4.5], steps: 18}
  - picture: *side
  - move: {tool: rod, to: [0, 0, -10.5], steps: 18}
  - picture: *under
  - picture: *side
outputs:
  vdb: hole_block.vdb
  meshes: [hole_block.glb, hole_block.obj]
