# Layer 1, large-scale displacement (§3.1).
#   LargeScaleDisplacement.cpp       the pipeline of its stages: attach, propagate, displace (the k-rule), splat
#   Attachments.h                    which source (a moving tool, the immobile set) holds each clay cell
#   BlockSweeps.h                    a source's pseudo-distance field under the paper's rule, block by block
#   Propagation.h                    a source's field under a finite reach (bucketed Dijkstra, cell by cell)
#   Splat.h                          the moved matter to the cells around its destination, in a fixed order
#   Sharpening.h                     beyond the paper: the splat's diffusion taken back, limited (one cell's kernel)
#   SplatSharpening.h                that kernel over the blocks the splat wrote
#   SupportLines.h                   beyond the paper: which cells' lines of clay reach a support (pushes stop there)
#   EveryPushStops.h                 whether they all do, cell by cell: then the step moves nothing and computes no field
#   LargeScaleDisplacementLayer.cpp  the layer as a pipeline stage: parameters, context, counters
#   DenseLargeScale.h                the dense reference the tests check it against
target_sources(vdbclay PRIVATE LargeScaleDisplacement.cpp LargeScaleDisplacementLayer.cpp)
