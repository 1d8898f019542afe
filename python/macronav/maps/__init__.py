"""Maps: the ``GridMap`` frame, map files (dungeon-nav PNG, ROS map_server, NumPy) and episode lists.

``read_map(path)`` / ``write_map(gridmap, path)`` dispatch on the extension; ``read_dungeon(path)`` also returns the
start and goal markers. Procedural maps come from ``macronav.core.generate_map``.
"""

from macronav.maps.files import (
    MapFileError,
    dungeon_root,
    read_dungeon,
    read_map,
    read_map_server,
    write_dungeon,
    write_map,
    write_map_server,
)
from macronav.maps.gridmap import DUNGEON_RESOLUTION, GridMap

__all__ = [
    "DUNGEON_RESOLUTION",
    "GridMap",
    "MapFileError",
    "dungeon_root",
    "read_dungeon",
    "read_map",
    "read_map_server",
    "write_dungeon",
    "write_map",
    "write_map_server",
]
