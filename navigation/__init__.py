"""Navigation: a scored scene's risk as top-down grids on the floor plane, and the ROS 2 nav2
costmap filter masks (map_server YAML + image) a robot's planner loads (docs/navigation.md).

Arrows: ``flows → reports → navigation → estimator``. Plain Python, no disk I/O in the core
(:func:`navigation.grid.costmap`); the writers and the run export are separate modules.
"""
