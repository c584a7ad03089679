# A press: a block of clay 2 x 2 x 1 world units on a table, its bottom layer held; a sphere of
# radius 0.25 pressed 0.25 into its top in 10 steps. Lengths in world units, so that the same
# scene runs at any resolution (clay.resolution: voxels per world unit), as a sweep varies it.
version: 1
name: press
clay:
  resolution: 16
  shapes:
    - add_box: {min_corner: [-1, -1, 0], max_corner: [1, 1, 1]}
scene:
  fluidity: 0.1
  count_components: false      # a diagnostic that visits every cell a step: not one of the layers
  undoable: false              # a batch run: no undo history
  fixed_boxes:
    - {min_corner: [-2, -2, -0.5], max_corner: [2, 2, 0.05]}
  tools:
    - {name: table, box: {min_corner: [-2, -2, -0.5], max_corner: [2, 2, -0.03]}, static: true}
    - {name: finger, sphere: {radius: 0.25}, position: [0, 0, 1.3]}
actions:
  - move: {tool: finger, to: [0, 0, 1.0], steps: 4}
  - move: {tool: finger, to: [0, 0, 0.75], steps: 10}
outputs:
  vdb: press.vdb
