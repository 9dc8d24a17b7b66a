"""Polygon worlds: the model, file formats, validation and the built-in scenario library.

>>> from potnav import worlds
>>> "u_trap" in worlds.names()
True
>>> worlds.load("saddle").obstacles[0].shape
Circle(center=(5.0, 5.0), radius=1.0)
"""

from potnav.worlds.checks import ParameterError
from potnav.worlds.generate import CLUTTERED_SEED, cluttered, large_world, random_world
from potnav.worlds.gridgen import (
    make_scenarios,
    maze_map,
    octile_astar,
    octile_distances,
    random_map,
    rooms_map,
)
from potnav.worlds.io import (
    MAX_COORD,
    MAX_FILE_BYTES,
    MAX_NAME_LENGTH,
    WorldError,
    from_dict,
    load,
    names,
    save,
    to_dict,
    validate,
)
from potnav.worlds.maps import (
    GridMap,
    Scenario,
    blocked_polygons,
    map_files,
    map_world,
    parse_map,
    parse_scen,
    read_map,
    read_scen,
    write_map,
    write_scen,
)
from potnav.worlds.model import EXPECTATIONS, Circle, Obstacle, World
from potnav.worlds.ompl_cfg import read_cfg
from potnav.worlds.polymaps import parse_poly, read_poly, write_poly
from potnav.worlds.sample import clear_of_obstacles, clearances, inside_walls, sample_free
from potnav.worlds.shortest import ShortestPath, VisibilityGraph, shortest_path
from potnav.worlds.sources import resolve

__all__ = [
    "World",
    "Obstacle",
    "Circle",
    "EXPECTATIONS",
    "WorldError",
    "ParameterError",
    "MAX_COORD",
    "MAX_FILE_BYTES",
    "MAX_NAME_LENGTH",
    "load",
    "resolve",
    "save",
    "names",
    "from_dict",
    "to_dict",
    "validate",
    "random_world",
    "large_world",
    "cluttered",
    "CLUTTERED_SEED",
    "sample_free",
    "clearances",
    "clear_of_obstacles",
    "inside_walls",
    "GridMap",
    "Scenario",
    "read_map",
    "parse_map",
    "write_map",
    "map_world",
    "blocked_polygons",
    "read_scen",
    "parse_scen",
    "write_scen",
    "map_files",
    "read_poly",
    "parse_poly",
    "write_poly",
    "read_cfg",
    "maze_map",
    "rooms_map",
    "random_map",
    "octile_astar",
    "octile_distances",
    "make_scenarios",
    "shortest_path",
    "ShortestPath",
    "VisibilityGraph",
]
