# Paper section 5.3, prints: a star-shaped stamp (a closed mesh, star.obj) pressed 3 voxels into a
# slab of nearly fluid clay resting on a table, then taken away: its print stays.
# (The second scene of examples/paper_folds_prints.py.)
version: 1
name: prints
clay:
  shapes:
    - add_box: {min_corner: [-14.5, -14.5, -0.5], max_corner: [14.5, 14.5, 7.5]}
scene:
  fluidity: 0.1
  tools:
    - {name: table, box: {min_corner: [-20, -20, -4], max_corner: [20, 20, -0.5]}, static: true}
    - {name: stamp, mesh: {path: star.obj}, position: [0, 0, 8.5]}
actions:
  - picture: &view {path: "{name}_pz_{step:03d}.png", direction: [0.25, -0.45, 1.0], width: 480, height: 360}
  - move: {tool: stamp, to: [0, 0, 5.5], steps: 12}
  - picture: *view
  - remove_tool: stamp     # take the stamp away to show its print
  - step: 1
  - picture: *view
outputs:
  vdb: prints.vdb
  meshes: [prints.glb, prints.obj]
