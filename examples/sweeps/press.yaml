# Speed against error of a press (press_scene.yaml): resolution, layer 1's rule (the pushes
# stopped at the table, the default, or the paper's k-rule, which squashes the block) and the
# relaxation's threshold, each run against a reference at a finer resolution with a strict
# threshold. (A press straight down towards the table is the same at any fluidity while the
# pushes stop at it: vary scene.fluidity under the paper's rule.)
#   vdbclay sweep examples/sweeps/press.yaml                          # an embedded LocalCluster
#   vdbclay sweep examples/sweeps/press.yaml --scheduler tcp://host:8786   # an existing cluster
scene: press_scene.yaml            # beside this file; or a scene file's content inline
vary:                              # the scene file's dotted keys -> the values to try
  clay.resolution: {from: 12, to: 20, step: 4}
  scene.pushes_stop_at_supports: [true, false]
  scene.excess_threshold: [1.01, 1.1]
collect: [steps_per_s, ms_per_layer, mass_drift, max_density, volume_change, distance, peak_memory]
reference:                         # the run the others are compared with (distance)
  clay.resolution: 32
  scene.excess_threshold: 1.001
output:                            # under the current folder
  table: out/sweeps/press.csv
  plots: out/sweeps/press
