"""OMPL.app's planar problems (``.cfg``): bounds, start and goal, with transcribed obstacles.

An OMPL.app problem file is an INI file whose ``[problem]`` section names the ``world`` and
``robot`` meshes and gives ``start.x``, ``start.y``, ``goal.x``, ``goal.y`` (and headings,
which a disk robot does not have) and the ``volume.min.x`` ... ``volume.max.y`` the robot's
reference point may move in. The meshes (COLLADA) cannot be read here, so the obstacles
come from a potnav world file beside the ``.cfg``: the world mesh's name with the suffix
``.json`` (``BugTrap_planar_env.dae`` is read as ``BugTrap_planar_env.json``). That file
gives the obstacles, the walls (``bounds``) and the disk that holds the robot
(``robot_radius``); the ``.cfg`` gives the start and the goal, which must lie in its volume.

potnav ships BugTrap and Maze so transcribed (``worlds.map_files()``), with the source of
every polygon named in the world file's description.
"""

from __future__ import annotations

import configparser
from pathlib import Path

from potnav.worlds.checks import show
from potnav.worlds.io import Where, load, read_text, validate
from potnav.worlds.model import World

__all__ = ["read_cfg"]

_NUMBERS = ("start.x", "start.y", "goal.x", "goal.y")
_VOLUME = ("volume.min.x", "volume.min.y", "volume.max.x", "volume.max.y")


def read_cfg(path, *, obstacles=None, robot_radius: float | None = None) -> World:
    """The :class:`World` of an OMPL.app planar ``.cfg`` problem (see the module
    docstring); ``obstacles`` names another potnav world file to take the obstacles,
    bounds and robot from, ``robot_radius`` overrides the robot's."""
    path = Path(path)
    where = Where(str(path))
    text = read_text(path, where)
    parser = configparser.ConfigParser(interpolation=None)
    try:
        parser.read_string(text, source=str(path))
    except configparser.Error as e:
        raise where.error(f"not an OMPL.app problem file: {' '.join(str(e).split())}") from None
    if not parser.has_section("problem"):
        raise where.error("no [problem] section")
    p = parser["problem"]
    values = {}
    for key in _NUMBERS + _VOLUME:
        if key not in p:
            raise where.error(f"[problem] has no {key}")
        try:
            values[key] = float(p[key])
        except ValueError:
            raise where.error(f"[problem] {key} must be a number, got {show(p[key])}") from None
    if obstacles is None:
        if "world" not in p:
            raise where.error("[problem] has no world (the mesh whose obstacles to read)")
        obstacles = path.parent / (Path(p["world"]).stem + ".json")
        try:
            there = obstacles.is_file()
        except OSError:  # e.g. a name too long for the file system
            there = False
        if not there:
            raise where.error(
                f"the world mesh {show(p['world'])} cannot be read here: its obstacles "
                f"are read from {obstacles.name} beside the .cfg, which is missing"
            )
    base = load(obstacles)
    start = (values["start.x"], values["start.y"])
    goal = (values["goal.x"], values["goal.y"])
    lo = (values["volume.min.x"], values["volume.min.y"])
    hi = (values["volume.max.x"], values["volume.max.y"])
    for label, q in (("start", start), ("goal", goal)):
        if not (lo[0] <= q[0] <= hi[0] and lo[1] <= q[1] <= hi[1]):
            raise where.error(
                f"the {label} ({q[0]:g}, {q[1]:g}) is outside the volume "
                f"[{lo[0]:g}, {hi[0]:g}] x [{lo[1]:g}, {hi[1]:g}]"
            )
    name = p.get("name", path.stem).strip() or path.stem
    world = base.replace(
        name=name,
        start=start,
        goal=goal,
        robot_radius=base.robot_radius if robot_radius is None else float(robot_radius),
        description=f"OMPL.app problem {name} ({path.name}). {base.description}",
    )
    return validate(world, str(path))
