"""Polygon worlds: the model, file formats, validation and the built-in scenario library.

>>> from potnav import worlds
>>> "u_trap" in worlds.names()
True
>>> worlds.load("saddle").obstacles[0].shape
Circle(center=(5.0, 5.0), radius=1.0)
"""

from potnav.worlds.checks import ParameterError
from potnav.worlds.generate import CLUTTERED_SEED, cluttered, large_world, random_world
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
from potnav.worlds.model import EXPECTATIONS, Circle, Obstacle, World
from potnav.worlds.sample import clear_of_obstacles, clearances, inside_walls, sample_free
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
]
