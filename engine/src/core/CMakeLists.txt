# core: the clay and what every component shares.
#   Clay.cpp        the density grid, sculpting edits, mass and statistics (Clay.h)
#   Shapes.cpp      the soft-edged solids the edits add and remove (Shapes.h)
#   MeshShape.cpp   a closed triangle mesh as a solid (meshToLevelSet; heavy, on its own)
#   EditHistory.cpp undo and redo: the leaf blocks an edit changed, within a memory budget
#   ChangeLog.cpp   the regions that changed, for the watchers (meshing, views)
#   Topology.cpp    pieces of clay (components of the cells >= iso)
#   MemoryBudget.cpp the process-wide memory budget operations check before allocating (MemoryBudget.h)
#   Version.cpp     the project's version (Version.h), defined for that file alone
#   Validate.h      argument checks shared by every component (private)
#   TileWalk.h      visits tiles node by node (private)
#   ClayBlocks.h    the leaf blocks of the clay as flat tables (private)
#   DenseBox.h      the dense box of the layers' references (private)
#   CellJournal.cpp the cells an operation wrote, as they were, to put back when it is refused (private)
#   BlockBufferCache.cpp freed block buffers kept for the next step (private)
#   GrowthCheck.h   the memory budget of working sets that grow a cell at a time (private)
# Header only: vdbclay/core/Blocks.h, the leaf blocks' size and layout and the six face
# directions (offsets, mask bits, opposites), defined once for every component.
target_sources(vdbclay PRIVATE Clay.cpp Shapes.cpp MeshShape.cpp EditHistory.cpp ChangeLog.cpp Topology.cpp
  MemoryBudget.cpp Version.cpp CellJournal.cpp BlockBufferCache.cpp)
set_property(SOURCE Version.cpp TARGET_DIRECTORY vdbclay APPEND PROPERTY COMPILE_DEFINITIONS VDBCLAY_VERSION="${PROJECT_VERSION}")
