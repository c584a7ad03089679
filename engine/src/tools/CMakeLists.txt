# tools: rigid tools and supports.
#   Tool.cpp          a tool's shape and its placement in the clay's index space (Tool.h)
#   ToolRoom.cpp      every tool at its pose, summed, and the allowed outward directions (private)
#   ClayUnderTool.h   the clay cells a tool shares, block by block (private)
#   ToolFields.h      a tool's sampled fields and an unrotated block's sampling (private)
target_sources(vdbclay PRIVATE Tool.cpp ToolRoom.cpp)
