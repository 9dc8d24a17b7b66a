r"""A Pymunk point robot in a polygon world: the physics that plans and agents meet.

Units are metres, seconds, kilograms and newtons. The robot is a disk of the world's
``robot_radius`` and mass ``m`` that never rotates; the obstacles are static Pymunk shapes
(non-convex polygons and polygons with holes are split into convex pieces), circles are
exact Pymunk circles, and the bounds are four thick static boxes outside the free rectangle.
Contacts are frictionless and inelastic: the robot slides along what it touches. The
overlap with what it touches stays under 1% of its radius (``OVERLAP_TRIGGER``: after a
substep in which a contact began, and at the end of a period with two shapes or more in
contact, where Pymunk's solver converges slowly, an overlap of more than 0.25% is undone
by the least displacement).

The robot is driven by a force :math:`F` that is held for one control period ``dt``,
integrated in ``substeps`` Pymunk steps of :math:`h = dt / \text{substeps}`. Pymunk resets a
body's force after every step, so the force enters as the space's uniform acceleration
:math:`F/m` (the robot is the only dynamic body), which is the same term of Pymunk's
velocity update and persists between substeps. Its velocity is never set.

Speed is bounded by linear drag, Pymunk's space damping: per substep

.. math:: v \leftarrow \gamma v + \frac{F}{m} h, \qquad \gamma = 1 - \frac{F_{max} h}{m v_{max}},

for each axis separately, so with :math:`|F_i| \le F_{max}` a speed :math:`|v_i| \le v_{max}`
stays so (the terminal speed under the largest force is exactly ``max_speed``) and the
displacement per substep is at most :math:`\sqrt 2\, v_{max} h`. Pymunk has no continuous
collision detection, so :class:`RobotParams` refuses limits that would let that exceed the
robot radius: the robot can then never step over a wall.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pymunk
import shapely

from potnav import worlds
from potnav.worlds.checks import ParameterError, fail, integer, positive

__all__ = ["RobotParams", "Contact", "PointRobot", "convex_pieces"]

try:  # Chipmunk's step, beneath Pymunk's Space.step (see PointRobot.step)
    from pymunk._chipmunk import lib as _chipmunk

    _CP_STEP = _chipmunk.cpSpaceStep
except (ImportError, AttributeError):  # another Pymunk: its Space.step throughout
    _CP_STEP = None

ROBOT, OBSTACLE = 1, 2
#: Overlap (a fraction of the robot radius) past which the robot is moved out of what it
#: touches after a substep (see ``PointRobot._resolve``): the stated tolerance of the
#: simulation is under 1% of the radius, and through a gap the robot needs at least
#: 99.5% of its diameter.
OVERLAP_TRIGGER = 0.0025
_ROBOT_CATEGORY = 0b1
#: Point and segment queries see the obstacles and walls, never the robot itself.
_QUERY_FILTER = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ _ROBOT_CATEGORY)


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """The robot's physics and the simulation's clock.

    Attributes:
      mass: kg.
      max_force: the largest force per axis, N (an action of ±1 in the env).
      max_speed: the terminal speed per axis under ``max_force``, m/s; the drag that sets it
        is :math:`c = F_{max} / v_{max}` N·s/m.
      dt: the control period, s: one force is held for this long (one env step).
      substeps: Pymunk steps per control period.
    """

    mass: float = 1.0
    max_force: float = 5.0
    max_speed: float = 1.0
    dt: float = 0.05
    substeps: int = 10

    @property
    def h(self) -> float:
        """The Pymunk step, s."""
        return self.dt / self.substeps

    @property
    def drag(self) -> float:
        """The per-substep velocity factor :math:`\\gamma`."""
        return 1.0 - self.max_force * self.h / (self.mass * self.max_speed)

    def validate(self, robot_radius: float) -> RobotParams:
        """Refuse non-positive or non-finite numbers, and limits that could tunnel."""
        for name in ("mass", "max_force", "max_speed", "dt"):
            positive("RobotParams", name, getattr(self, name))
        integer("RobotParams", "substeps", self.substeps, 1)
        positive("World", "robot_radius", robot_radius)  # (a simulation needs a disk)
        step = math.sqrt(2.0) * self.max_speed * self.h
        if step >= robot_radius:
            raise ParameterError(
                f"RobotParams: at max_speed {self.max_speed} m/s the robot moves up to "
                f"{step:.4g} m per substep (sqrt(2) * max_speed * dt / substeps), not below its "
                f"radius {robot_radius} m, so it could pass through a wall; lower max_speed or dt, "
                f"or raise substeps"
            )
        if self.drag <= 0:
            raise ParameterError(
                f"RobotParams: max_force {self.max_force} N reaches max_speed {self.max_speed} m/s "
                f"within one substep of {self.h:.4g} s (mass {self.mass} kg); raise substeps "
                f"or mass, or lower max_force"
            )
        return self


@dataclasses.dataclass
class Contact:
    """One contact between the robot and an obstacle (or ``"wall"``): the control period in
    which it began and ended (``start_time``, ``end_time``: the periods' start and end, s;
    ``None`` while it lasts), where the robot was when it began, and how deep the robot went
    (m, >= 0, the deepest at the end of a control period)."""

    obstacle: str
    start_time: float
    position: tuple[float, float]
    end_time: float | None = None
    depth: float = 0.0


def _is_convex(poly) -> bool:
    return abs(poly.convex_hull.area - poly.area) <= 1e-9 * max(poly.area, 1e-12)


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_pieces(polygon) -> list[list[tuple[float, float]]]:
    """Split a shapely polygon (non-convex, possibly with holes) into convex pieces whose
    union is the polygon: vertex lists, counter-clockwise.

    Shapely's constrained Delaunay triangulation, then Hertel and Mehlhorn's merge: every
    diagonal between two triangles is removed, in one pass, when the union stays convex at
    both of its ends (a local test on a half-edge structure), which leaves at most four
    times the fewest convex pieces. Near-linear in the vertex count (5,000 vertices take
    well under a second)."""
    if _is_convex(polygon) and not polygon.interiors:
        return [list(shapely.geometry.polygon.orient(polygon).exterior.coords)[:-1]]
    nxt: dict = {}  # half-edge (a, b) -> the next half-edge of its face, (b, c)
    prv: dict = {}
    for t in shapely.constrained_delaunay_triangles(polygon).geoms:
        v = [tuple(map(float, c)) for c in t.exterior.coords[:3]]
        if _cross(*v) == 0:
            continue  # a degenerate triangle has no area to cover
        if _cross(*v) < 0:
            v.reverse()
        edges = [(v[i], v[(i + 1) % 3]) for i in range(3)]
        for i in range(3):
            nxt[edges[i]] = edges[(i + 1) % 3]
            prv[edges[(i + 1) % 3]] = edges[i]
    for e in list(nxt):
        a, b = e
        twin = (b, a)
        if e not in nxt or twin not in nxt:
            continue  # a boundary edge, or a diagonal already removed
        # Removing the diagonal a-b joins the face of (a, b) (..., p, a, b, n, ...) with
        # that of (b, a) (..., q, b, a, m, ...): the corners at a (p, a, m) and at b
        # (q, b, n) must stay convex.
        p, n = prv[e][0], nxt[e][1]
        q, m = prv[twin][0], nxt[twin][1]
        if _cross(p, a, m) < 0 or _cross(q, b, n) < 0:
            continue
        pe, ne, qe, me = prv[e], nxt[e], prv[twin], nxt[twin]
        nxt[pe], prv[me] = me, pe
        nxt[qe], prv[ne] = ne, qe
        for h in (e, twin):
            del nxt[h], prv[h]
    pieces, seen = [], set()
    for e in nxt:
        if e in seen:
            continue
        face, h = [], e
        while h not in seen:
            seen.add(h)
            face.append(h[0])
            h = nxt[h]
        pieces.append(face)
    return pieces


#: Pieces of a disk workspace's wall: its circle is approximated by this many chords, each
#: touching the circle at its midpoint (the free disk is inscribed; at a chord's ends the
#: wall lies R (1/cos(pi/n) - 1) = 0.36 mm outside the circle for R = 4.8 m).
DISK_WALL_PIECES = 256


def wall_pieces(world) -> list:
    """The wall as convex static pieces (vertex lists): four thick boxes around the bounds,
    or, for a disk workspace, :data:`DISK_WALL_PIECES` thick trapezoids around its circle."""
    xmin, ymin, xmax, ymax = world.bounds
    t = max(xmax - xmin, ymax - ymin)  # walls as thick as the world is wide
    if world.workspace is None:
        return [
            [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
            for x0, y0, x1, y1 in [
                (xmin - t, ymin - t, xmax + t, ymin),
                (xmin - t, ymax, xmax + t, ymax + t),
                (xmin - t, ymin, xmin, ymax),
                (xmax, ymin, xmax + t, ymax),
            ]
        ]
    (cx, cy), r = world.workspace.center, world.workspace.radius
    n = DISK_WALL_PIECES
    a = 2 * math.pi * np.arange(n + 1) / n
    inner, outer = r / math.cos(math.pi / n), (r + t) / math.cos(math.pi / n)
    return [
        [
            (cx + inner * math.cos(a[k]), cy + inner * math.sin(a[k])),
            (cx + outer * math.cos(a[k]), cy + outer * math.sin(a[k])),
            (cx + outer * math.cos(a[k + 1]), cy + outer * math.sin(a[k + 1])),
            (cx + inner * math.cos(a[k + 1]), cy + inner * math.sin(a[k + 1])),
        ]
        for k in range(n)
    ]


class PointRobot:
    """A disk robot in a Pymunk space built from a :class:`worlds.World`.

    ``step(force)`` holds ``force`` (N, ``[2]``; each axis clipped to ``±max_force``) for
    ``dt`` seconds. ``position``, ``velocity`` and ``time`` read the state; ``clearance()``
    is the distance from the robot's surface to the nearest obstacle or wall (negative when
    they overlap); ``contacts`` lists every :class:`Contact`, recorded by Pymunk's collision
    callbacks, and ``touching`` says whether the robot is in contact now.

    Examples:
      >>> from potnav import worlds
      >>> robot = PointRobot(worlds.load("open"))
      >>> robot.step([5.0, 0.0])  # the largest force, from rest, for one period
      >>> p = robot.params
      >>> g = p.drag  # v = (F/m) h (1 + g + ... + g^9)
      >>> robot.velocity[0] - p.max_force / p.mass * p.h * (1 - g ** 10) / (1 - g) < 1e-12
      True
      >>> robot.time
      0.05
    """

    def __init__(self, world, params: RobotParams = RobotParams(), position=None):
        self.world = world if isinstance(world, worlds.World) else worlds.load(world)
        self.params = params.validate(self.world.robot_radius)
        space = pymunk.Space()
        # Pymunk's default slop (0.1) is in the space's units: here 100% of the radius.
        space.collision_slop = 0.001 * self.world.robot_radius
        space.damping = self.params.drag ** (1.0 / self.params.h)
        self.space = space
        self.obstacle_of = {}
        self.wall_shapes = set()  # the four bounds walls (an obstacle may be named "wall")
        for o in self.world.obstacles:
            if o.is_circle:
                shapes = [
                    pymunk.Circle(
                        space.static_body, o.shape.radius, offset=tuple(map(float, o.shape.center))
                    )
                ]
            else:
                shapes = [pymunk.Poly(space.static_body, verts) for verts in convex_pieces(o.shape)]
            for s in shapes:
                self.obstacle_of[s] = o.id
        xmin, ymin, xmax, ymax = self.world.bounds
        for verts in wall_pieces(self.world):
            wall = pymunk.Poly(space.static_body, verts)
            self.obstacle_of[wall] = "wall"
            self.wall_shapes.add(wall)
        for s in self.obstacle_of:
            s.collision_type, s.friction, s.elasticity = OBSTACLE, 0.0, 0.0
        space.add(*self.obstacle_of)
        self.body = pymunk.Body(self.params.mass, math.inf)
        self.shape = pymunk.Circle(self.body, self.world.robot_radius)
        self.shape.collision_type, self.shape.friction, self.shape.elasticity = ROBOT, 0.0, 0.0
        self.shape.filter = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY)
        space.add(self.body, self.shape)
        self._diagonal = math.hypot(xmax - xmin, ymax - ymin)
        self._max_move = 1.5 * math.sqrt(2.0) * self.params.max_speed * self.params.dt + 1e-9
        self._register()
        self.reset(self.world.start if position is None else position)

    def _register(self):
        # Only begin and separate: they fire when a contact changes, so a robot resting
        # against a wall costs no Python call per substep.
        self.space.on_collision(ROBOT, OBSTACLE, begin=self._begin, separate=self._separate)

    def __setstate__(self, state):
        # Pymunk pickles the space (bodies, shapes, contact state); the callbacks are ours.
        self.__dict__.update(state)
        self._register()

    # Collision callbacks: Pymunk calls them during space.step.
    def _begin(self, arbiter, space, data):
        other = arbiter.shapes[1] if arbiter.shapes[0] is self.shape else arbiter.shapes[0]
        p = self.body.position
        self._open[other] = Contact(self.obstacle_of[other], self.time, (p.x, p.y))
        self.contacts.append(self._open[other])
        self.touched = self._begun = True

    def _separate(self, arbiter, space, data):
        c = self._open.pop(
            arbiter.shapes[1] if arbiter.shapes[0] is self.shape else arbiter.shapes[0], None
        )
        if c is not None:
            c.end_time = self.time + self.params.dt  # during a step: the period's end

    def reset(self, position, velocity=(0.0, 0.0)):
        """Put the robot at ``position`` (m) with ``velocity`` (m/s); clears the contacts."""
        # Re-adding the shape ends Pymunk's open contacts, so a contact at the new position
        # begins afresh (and is seen) at the next step.
        if getattr(self, "_open", None) is not None:
            self.space.remove(self.shape)
            self.space.add(self.shape)
        self.body.position = (float(position[0]), float(position[1]))
        self.body.velocity = (float(velocity[0]), float(velocity[1]))
        self.space.reindex_shapes_for_body(self.body)
        self.space.gravity = (0.0, 0.0)
        self.time = 0.0
        self.n_steps = 0
        self._hint = (self._diagonal, 0)  # (distance at the last query, at which step)
        self.contacts: list[Contact] = []
        self._open: dict = {}
        self.touched = self._begun = False

    @property
    def touching(self) -> bool:
        return bool(self._open)

    def step(self, force) -> None:
        """Hold ``force`` (N; each axis clipped to ±max_force) for one control period."""
        fmax = self.params.max_force
        fx, fy = float(force[0]), float(force[1])
        if fx != fx or fy != fy:
            fail("PointRobot.step", "force", "finite", force)
        fx = fmax if fx > fmax else (-fmax if fx < -fmax else fx)
        fy = fmax if fy > fmax else (-fmax if fy < -fmax else fy)
        m = self.params.mass
        self.space.gravity = (fx / m, fy / m)
        self.touched = bool(self._open)
        h = self.params.h
        step = self.space.step
        # After the first substep (whose wrapper adds what waits to be added), Chipmunk's
        # own step: the same physics without Pymunk's per-call bookkeeping, which cost
        # twice the step itself (nothing is added or removed during a period).
        handle = getattr(self.space, "_space", None)
        fast = _CP_STEP if handle is not None and not self.space.threaded else None
        for k in range(self.params.substeps):
            if k and fast is not None:
                fast(handle, h)
            else:
                step(h)
            # An impact sinks in up to one substep's move: undone at once.
            if self._begun:
                self._begun = False
                self._resolve()
        # A lasting single contact the solver holds (to 0.1% of the radius); two or more it
        # may not, but it loses ground slowly: undone once a period.
        if len(self._open) > 1:
            self._resolve()
        self.n_steps += 1
        self.time = self.n_steps * self.params.dt
        if self._open:  # the depth of each open contact, at the end of the period
            p, r = self.body.position, self.world.robot_radius
            for shape, c in self._open.items():
                depth = r - shape.point_query(p).distance
                if depth > c.depth:
                    c.depth = depth

    def _resolve(self) -> None:
        """Moves the robot out of what it overlaps by more than :data:`OVERLAP_TRIGGER`
        of its radius, by the least displacement that clears every shape within its
        radius (linearised: a quadratic programme in two unknowns, solved exactly over its
        active sets). Pymunk's solver alone converges slowly where the robot is wedged
        between two surfaces (an acute corner amplifies the push by 1/sin(angle/2)): there
        it would let the robot sink in, and through a gap a little narrower than the robot.
        Called after a substep in which a contact began (an impact sinks in up to one
        substep's move, which the solver's bias would take many substeps to undo) and at
        the end of a period with two shapes or more in contact (a wedge loses ground
        slowly: the tests push into pockets of 2° to 90° for 100,000 steps); the velocity
        is left to the solver."""
        r = self.world.robot_radius
        trigger = (1.0 - OVERLAP_TRIGGER) * r
        for _ in range(4):
            p = self.body.position
            nearest = self.space.point_query_nearest((p.x, p.y), trigger, _QUERY_FILTER)
            if nearest is None or nearest.distance >= trigger:
                return  # the usual case, and the cheap query: no overlap to speak of
            hits = [
                (h.distance, h.gradient)
                for h in self.space.point_query((p.x, p.y), r, _QUERY_FILTER)
            ]
            # Constraints n_i . delta >= r - d_i (the target: touching, no overlap).
            need = [(float(g.x), float(g.y), r - d) for d, g in hits]
            best = None
            candidates = [(nx * b, ny * b) for nx, ny, b in need if b > 0]
            for i in range(len(need)):
                for j in range(i + 1, len(need)):
                    (ax, ay, ba), (bx, by, bb) = need[i], need[j]
                    det = ax * by - ay * bx
                    if abs(det) > 1e-12:
                        candidates.append(((ba * by - bb * ay) / det, (ax * bb - bx * ba) / det))
            for dx, dy in candidates:
                if all(nx * dx + ny * dy >= b - 1e-12 * r for nx, ny, b in need):
                    if best is None or dx * dx + dy * dy < best[0] * best[0] + best[1] * best[1]:
                        best = (dx, dy)
            if best is None:
                return  # enclosed on every side: nothing moves it out
            self.body.position = (p.x + best[0], p.y + best[1])
            self.space.reindex_shapes_for_body(self.body)

    @property
    def position(self) -> tuple[float, float]:
        p = self.body.position
        return (p.x, p.y)

    @property
    def velocity(self) -> tuple[float, float]:
        v = self.body.velocity
        return (v.x, v.y)

    def point_query(self, point, distance):
        """Pymunk's point queries of the world's shapes (obstacles and walls, not the robot)
        within ``distance`` of ``point``: ``pymunk.PointQueryInfo`` each."""
        return self.space.point_query(point, distance, _QUERY_FILTER)

    def clearance(self, position=None) -> float:
        """Distance from the robot's surface (at ``position``, default the robot's) to the
        nearest obstacle or wall, m; negative when they overlap."""
        if position is not None:
            p = (float(position[0]), float(position[1]))
            return (
                self.space.point_query_nearest(p, self._diagonal, _QUERY_FILTER).distance
                - self.world.robot_radius
            )
        # The robot moves at most sqrt(2) max_speed dt per step, so the nearest shape is
        # within the last distance plus that: a tight query is cheaper than the world's.
        p = self.body.position
        reach = self._hint[0] + (self.n_steps - self._hint[1]) * self._max_move
        info = self.space.point_query_nearest(p, min(reach, self._diagonal), _QUERY_FILTER)
        if info is None:
            info = self.space.point_query_nearest(p, self._diagonal, _QUERY_FILTER)
        self._hint = (info.distance, self.n_steps)
        return info.distance - self.world.robot_radius

    def scan(self, directions, max_range: float) -> np.ndarray:
        """Range scan from the robot's centre: along each unit vector of ``directions``
        (``[n, 2]``, world frame) the distance to the first obstacle or wall, capped at
        ``max_range`` (m)."""
        px, py = self.body.position
        query = self.space.segment_query_first
        out = np.full(len(directions), float(max_range))
        for i, (c, s) in enumerate(directions):
            hit = query((px, py), (px + max_range * c, py + max_range * s), 0.0, _QUERY_FILTER)
            if hit is not None:
                out[i] = hit.alpha * max_range
        return out
