# Paper section 5.1, bending: a bar of clay against a support post, its far end held; a finger
# pushes the bar beyond the post by a quarter of its length, a quarter voxel a step, and the bar
# bends like real clay. (The scene of examples/paper_bend.py at its default length, 48 voxels.)
version: 1
name: bend
clay:
  voxel_size: 1.0
  shapes:
    - add_box: {min_corner: [-0.5, -4.5, -4.5], max_corner: [47.5, 3.5, 3.5]}
scene:
  fixed_boxes:
    - {min_corner: [-1, -48, -48], max_corner: [7.2, 48, 48]}
  tools:
    - {name: post, cylinder: {a: [0, 0, -48], b: [0, 0, 48], radius: 2.5}, position: [16.8, 7.0, 0], static: true}
    - {name: finger, sphere: {radius: 4.0}, position: [43.2, -9.5, 0]}
actions:
  - picture: &view {path: "{name}_pz_{step:03d}.png", direction: [0.25, -0.45, 1.0], width: 480, height: 360}
  - move: {tool: finger, by: [0, 3, 0], steps: 12}
  - picture: *view
  - move: {tool: finger, by: [0, 3, 0], steps: 12}
  - picture: *view
  - move: {tool: finger, by: [0, 3, 0], steps: 12}
  - picture: *view
  - move: {tool: finger, by: [0, 3, 0], steps: 12}
  - picture: *view
outputs:
  vdb: bend.vdb
  meshes: [bend.glb, bend.obj]
