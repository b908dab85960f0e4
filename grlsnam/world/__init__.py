"""The world (paper Sec. 5, App. F): scenes and their JSON format, the generators and the families
that draw train/test scenes from them, dungeon raster maps, and the grid planner (shortest feasible
paths, SPL's reference length). Plain data: none of it loads Warp or torch."""
