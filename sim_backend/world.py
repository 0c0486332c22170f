"""Simulated worlds: walls, obstacles, landmarks, sources — as data, with vectorised geometry.

Frame: x east, y north, metres; headings ``theta`` in radians counter-clockwise
from east. (Compass headings, clockwise from north in degrees, are derived in
:mod:`sim_backend.body`.)

A world is a TOML (or JSON) file, or the same dict in Python::

    name = "my-lab"
    size = [5.0, 4.0]              # metres; the outer walls are added (enclosed = true)
    start = [1.0, 1.0, 0.0]        # x, y, theta
    walls = [[2.5, 0.0, 2.5, 1.6], [2.5, 2.4, 2.5, 4.0]]   # segments x1, y1, x2, y2
    obstacles = [[3.5, 2.5, 4.0, 3.0]]                      # rectangles xmin, ymin, xmax, ymax
    [[landmarks]]
    id = 0
    pos = [0.1, 0.1]
    texture = 3                    # optional: the post's visual pattern (default: id)
    [[sources]]
    kind = "drink"                 # eat | drink | rest
    pos = [4.5, 0.5]
    radius = 0.25

The presets ``one-room``, ``two-rooms`` and ``four-rooms`` (section 4 and
Table 1 of the paper) ship in ``sim_backend/worlds/``. Every geometry query is
vectorised over rays, animats and segments at once.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

SOURCE_KINDS = ("eat", "drink", "rest")
DEFAULT_CLEARANCE = 0.16  # a Koala's body radius: the start pose must leave it free
_TOP_KEYS = {"name", "size", "start", "walls", "obstacles", "landmarks", "sources", "enclosed", "description",
             "wall_height"}


class WorldError(ValueError):
    """An invalid world description; the message names the field."""


@dataclass(frozen=True)
class Landmark:
    id: int
    x: float
    y: float
    texture: int


@dataclass(frozen=True)
class Source:
    kind: str
    x: float
    y: float
    radius: float


@dataclass
class World:
    name: str
    size: tuple[float, float]
    start: tuple[float, float, float]
    segments: np.ndarray  # (N, 4) x1, y1, x2, y2 — walls and obstacle sides
    segment_texture: np.ndarray  # (N,) int
    landmarks: list[Landmark] = field(default_factory=list)
    sources: list[Source] = field(default_factory=list)
    obstacles: list[tuple[float, float, float, float]] = field(default_factory=list)
    wall_height: float = 0.6
    description: str = ""
    _enclosed: bool = field(default=True, repr=False, compare=False)  # set by the loader
    _n_walls: int = field(default=0, repr=False, compare=False)

    def __post_init__(self) -> None:
        seg = np.asarray(self.segments, dtype=float).reshape(-1, 4)
        self.segments = seg
        self.segment_texture = np.asarray(self.segment_texture, dtype=int).reshape(-1)
        # Contiguous 1-D columns: the hot loops below broadcast them against (M, K, 1) arrays.
        self._px, self._py = seg[:, 0].copy(), seg[:, 1].copy()
        self._sx, self._sy = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
        len2 = self._sx**2 + self._sy**2
        self._inv_len2 = np.where(len2 > 0, 1.0 / np.where(len2 > 0, len2, 1.0), 0.0)
        self.segment_length = np.sqrt(len2)
        # where segments end (a door post, a corner, an obstacle's corner): IR cones see them (body.py)
        self.endpoints = np.unique(seg.reshape(-1, 2), axis=0) if len(seg) else np.zeros((0, 2))
        self.landmark_xy = np.array([[lm.x, lm.y] for lm in self.landmarks], dtype=float).reshape(-1, 2)
        self.landmark_ids = np.array([lm.id for lm in self.landmarks], dtype=int)
        self.landmark_texture = np.array([lm.texture for lm in self.landmarks], dtype=int)

    # -- loading -----------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: dict, origin: str = "<dict>", clearance: float = DEFAULT_CLEARANCE) -> World:
        return _build(d, origin, clearance)

    @classmethod
    def load(cls, name_or_path: str | Path, clearance: float = DEFAULT_CLEARANCE) -> World:
        """A preset by name (``one-room``...) or a .toml/.json file."""
        text, origin, suffix = _read_source(name_or_path)
        try:
            d = json.loads(text) if suffix == ".json" else tomllib.loads(text)
        except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
            raise WorldError(f"{origin}: not valid {suffix[1:].upper()}: {e}") from None
        return _build(d, origin, clearance)

    @classmethod
    def rectangle(cls, width: float, height: float, start: tuple[float, float, float] | None = None) -> World:
        st = start if start is not None else (width / 2, height / 2, 0.0)
        return _build({"name": f"room-{width}x{height}", "size": [width, height], "start": list(st)},
                      "<rectangle>", 0.0)

    # -- geometry --------------------------------------------------------------------------
    def _ray_params(self, ox, oy, dx, dy):
        """For rays o + t d against all segments p + u s: (t, hit) without dividing by zero.

        Solving o + t d = p + u s with 2-D cross products; the sign of the
        denominator is folded into the numerators so that the range tests need no
        division (and no floating-point error state)."""
        wx, wy = self._px - ox, self._py - oy
        denom = dx * self._sy - dy * self._sx
        sign = np.where(denom < 0, -1.0, 1.0)
        a = denom * sign
        nt = (wx * self._sy - wy * self._sx) * sign
        nu = (wx * dy - wy * dx) * sign
        return a, nt, nu

    def _ray_hits(self, origins: np.ndarray, angles: np.ndarray):
        """Hit distances (M, K, N) of every ray against every segment (inf for a miss), and nu, a for u."""
        o = np.asarray(origins, dtype=float).reshape(-1, 2)
        ang = np.asarray(angles, dtype=float).reshape(len(o), -1)
        a, nt, nu = self._ray_params(o[:, 0, None, None], o[:, 1, None, None],
                                     np.cos(ang)[..., None], np.sin(ang)[..., None])
        hit = (a > 1e-12) & (nt > 1e-9 * a) & (nu >= 0) & (nu <= a)
        return np.divide(nt, a, out=np.full(a.shape, np.inf), where=hit), nu, a, ang.shape

    def ray_distance(self, origins: np.ndarray, angles: np.ndarray, max_range: float = np.inf) -> np.ndarray:
        """Distance (M, K) to the first segment along each ray (inf if none within ``max_range``).

        ``origins`` (M, 2), ``angles`` (M, K) in radians (world frame)."""
        t, _, _, shape = self._ray_hits(origins, angles)
        d = t.min(axis=-1) if t.shape[-1] else np.full(shape, np.inf)
        return np.where(d <= max_range, d, np.inf)

    def ray_cast(self, origins: np.ndarray, angles: np.ndarray, max_range: float = np.inf):
        """Like :meth:`ray_distance`, plus ``seg`` (M, K) the segment hit (-1 for none) and
        ``u`` (M, K) where along it, 0..1 (for textures)."""
        t, nu, a, _ = self._ray_hits(origins, angles)
        seg = np.argmin(t, axis=-1)
        dist = np.take_along_axis(t, seg[..., None], axis=-1)[..., 0]
        u = np.divide(np.take_along_axis(nu, seg[..., None], axis=-1)[..., 0],
                      np.take_along_axis(a, seg[..., None], axis=-1)[..., 0],
                      out=np.zeros(dist.shape), where=np.isfinite(dist))
        none = ~(dist <= max_range)
        return np.where(none, np.inf, dist), np.where(none, -1, seg), np.where(none, 0.0, u)

    def distance_to_segments(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point (M, 2) to each segment: (M, N)."""
        q = np.asarray(points, dtype=float).reshape(-1, 2)
        rx, ry = q[:, 0, None] - self._px, q[:, 1, None] - self._py
        u = np.clip((rx * self._sx + ry * self._sy) * self._inv_len2, 0.0, 1.0)
        ex, ey = rx - u * self._sx, ry - u * self._sy
        return np.sqrt(ex * ex + ey * ey)

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest wall: (M,)."""
        q = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(self.segments) == 0:
            return np.full(len(q), np.inf)
        rx, ry = q[:, 0, None] - self._px, q[:, 1, None] - self._py
        u = np.clip((rx * self._sx + ry * self._sy) * self._inv_len2, 0.0, 1.0)
        ex, ey = rx - u * self._sx, ry - u * self._sy
        return np.sqrt((ex * ex + ey * ey).min(axis=1))

    def crosses_wall(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """Whether the straight move p0 -> p1 (M, 2 each) crosses any segment: (M,)."""
        p0 = np.asarray(p0, dtype=float).reshape(-1, 2)
        d = np.asarray(p1, dtype=float).reshape(-1, 2) - p0
        a, nt, nu = self._ray_params(p0[:, 0, None], p0[:, 1, None], d[:, 0, None], d[:, 1, None])
        return ((a > 1e-12) & (nt >= 0) & (nt <= a) & (nu >= 0) & (nu <= a)).any(axis=1)

    def disc_collides(self, points: np.ndarray, radius: float) -> np.ndarray:
        return self.clearance(points) < radius

    def _occluders(self) -> tuple[np.ndarray, np.ndarray]:
        """Segments that can hide a landmark, as float32 (P, S) arrays.

        The enclosure cannot (landmarks and robot are inside it), and an obstacle
        hides exactly what one of its two diagonals hides (a sight line between two
        outside points that enters a convex rectangle crosses a diagonal), so 2
        segments stand for its 4 sides. Fewer segments is what makes sightings for
        many animats cheap enough to run every cycle.
        """
        n_outer = 4 if self._enclosed else 0
        walls = self.segments[n_outer : n_outer + self._n_walls]
        diags = [[x0, y0, x1, y1] for x0, y0, x1, y1 in self.obstacles] + \
                [[x0, y1, x1, y0] for x0, y0, x1, y1 in self.obstacles]
        occ = np.vstack([walls, np.array(diags, float).reshape(-1, 4)]) if len(diags) else walls
        if not self._enclosed:
            occ = self.segments
        p = occ[:, :2].astype(np.float32)
        return p, (occ[:, 2:] - occ[:, :2]).astype(np.float32)

    def landmark_view(self, points: np.ndarray):
        """Landmarks seen from each point: ``visible`` (M, L) bool, ``bearing`` (M, L) world angle
        (radians CCW from east), ``dist`` (M, L). A landmark is hidden when a wall or obstacle
        cuts the line of sight (landmarks on a wall's face are not hidden by that wall)."""
        q = np.asarray(points, dtype=float).reshape(-1, 2)
        vx = self.landmark_xy[:, 0] - q[:, 0, None]  # (M, L)
        vy = self.landmark_xy[:, 1] - q[:, 1, None]
        dist = np.sqrt(vx * vx + vy * vy)
        bearing = np.arctan2(vy, vx)
        if not hasattr(self, "_occ"):
            p, sv = self._occluders()
            lm = self.landmark_xy.astype(np.float32)
            # side of each landmark w.r.t. each occluder's line, (L, N): fixed for the world;
            # a landmark within 1 mm of the line counts as on it (a post on a wall's face).
            side_l = sv[:, 0] * (lm[:, 1, None] - p[:, 1]) - sv[:, 1] * (lm[:, 0, None] - p[:, 0])
            side_l[np.abs(side_l) < 1e-3 * np.hypot(sv[:, 0], sv[:, 1])] = 0.0
            self._occ = (p, sv, side_l)
        p, sv, side_l = self._occ
        if len(p) == 0 or len(self.landmarks) == 0:
            return np.ones(dist.shape, bool), bearing, dist
        q32 = q.astype(np.float32)
        pqx, pqy = p[:, 0] - q32[:, 0, None], p[:, 1] - q32[:, 1, None]  # (M, N)
        side_q = sv[:, 1] * pqx - sv[:, 0] * pqy  # robot's side of each occluder line, (M, N)
        opposite = (side_q[:, None, :] * side_l[None]) < 0  # (M, L, N)
        vx32, vy32 = vx.astype(np.float32)[..., None], vy.astype(np.float32)[..., None]
        c1 = vx32 * pqy[:, None, :] - vy32 * pqx[:, None, :]  # occluder start vs. the sight line
        c2 = c1 + (vx32 * sv[:, 1] - vy32 * sv[:, 0])  # occluder end
        blocked = (opposite & ((c1 * c2) <= 0)).any(axis=-1)
        return ~blocked, bearing, dist

    def free_cells(self, cell: float = 0.25, clearance: float = DEFAULT_CLEARANCE) -> np.ndarray:
        """Centres (K, 2) of grid cells a robot of ``clearance`` radius can occupy and reach from the start."""
        nx, ny = int(math.ceil(self.size[0] / cell)), int(math.ceil(self.size[1] / cell))
        xs, ys = (np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
        ok = (self.clearance(pts) >= clearance) & ~self.inside_obstacle(pts)
        ok = ok.reshape(nx, ny)
        # flood fill from the start cell: only what the robot can reach counts as free
        from scipy import ndimage

        labels, _ = ndimage.label(ok)
        sx = min(nx - 1, int(self.start[0] / cell))
        sy = min(ny - 1, int(self.start[1] / cell))
        if labels[sx, sy] == 0:
            return pts[ok.ravel()]
        return pts[(labels == labels[sx, sy]).ravel()]

    def inside_obstacle(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        inside = np.zeros(len(p), bool)
        for x0, y0, x1, y1 in self.obstacles:
            inside |= (p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1)
        out = (p[:, 0] < 0) | (p[:, 1] < 0) | (p[:, 0] > self.size[0]) | (p[:, 1] > self.size[1])
        return inside | out

    def source_at(self, points: np.ndarray) -> list[str | None]:
        """The source kind each point stands on (or None)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        out: list[str | None] = [None] * len(p)
        for s in self.sources:
            on = np.hypot(p[:, 0] - s.x, p[:, 1] - s.y) <= s.radius
            for i in np.nonzero(on)[0]:
                out[i] = out[i] or s.kind
        return out

    def to_dict(self) -> dict:
        n_outer = 4 if self._enclosed else 0
        return {
            "name": self.name, "size": list(self.size), "start": list(self.start),
            "enclosed": self._enclosed, "wall_height": self.wall_height,
            "walls": [list(map(float, s)) for s in self.segments[n_outer : n_outer + self._n_walls]],
            "obstacles": [list(o) for o in self.obstacles],
            "landmarks": [{"id": lm.id, "pos": [lm.x, lm.y], "texture": lm.texture} for lm in self.landmarks],
            "sources": [{"kind": s.kind, "pos": [s.x, s.y], "radius": s.radius} for s in self.sources],
        }


PRESETS = ("one-room", "two-rooms", "four-rooms")


def _read_source(name_or_path: str | Path) -> tuple[str, str, str]:
    name = str(name_or_path)
    if name in PRESETS:
        res = resources.files("sim_backend") / "worlds" / f"{name}.toml"
        return res.read_text(), f"preset {name!r}", ".toml"
    path = Path(name)
    if not path.exists():
        raise WorldError(f"world {name!r}: no such preset ({', '.join(PRESETS)}) or file")
    if path.suffix not in (".toml", ".json"):
        raise WorldError(f"world file {name!r}: expected a .toml or .json file")
    return path.read_text(), str(path), path.suffix


def _num_list(origin: str, key: str, value, n: int) -> list[float]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise WorldError(f"{origin}: {key} must be a list of {n} numbers, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise WorldError(f"{origin}: {key} must hold finite numbers, got {value!r}")
        out.append(float(v))
    return out


def _rect_sides(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]


def _build(d: dict, origin: str, clearance: float) -> World:
    if not isinstance(d, dict):
        raise WorldError(f"{origin}: a world is a table/object, got {type(d).__name__}")
    unknown = set(d) - _TOP_KEYS
    if unknown:
        raise WorldError(f"{origin}: unknown key(s) {sorted(unknown)}; known: {sorted(_TOP_KEYS)}")
    for key in ("name", "size", "start"):
        if key not in d:
            raise WorldError(f"{origin}: missing key {key!r}")
    name = d["name"]
    if not isinstance(name, str) or not name:
        raise WorldError(f"{origin}: name must be a non-empty string")
    w, h = _num_list(origin, "size", d["size"], 2)
    if w <= 0 or h <= 0:
        raise WorldError(f"{origin}: size {d['size']} must be positive")
    start = _num_list(origin, "start", d["start"], 3)
    enclosed = d.get("enclosed", True)
    if not isinstance(enclosed, bool):
        raise WorldError(f"{origin}: enclosed must be true or false")
    wall_height = float(d.get("wall_height", 0.6))
    segs: list[list[float]] = _rect_sides(0.0, 0.0, w, h) if enclosed else []
    tex: list[int] = [0, 1, 2, 3] if enclosed else []
    walls = d.get("walls", [])
    if not isinstance(walls, list):
        raise WorldError(f"{origin}: walls must be a list of [x1, y1, x2, y2]")
    for i, s in enumerate(walls):
        seg = _num_list(origin, f"walls[{i}]", s, 4)
        if math.hypot(seg[2] - seg[0], seg[3] - seg[1]) < 1e-6:
            raise WorldError(f"{origin}: walls[{i}] has zero length")
        segs.append(seg)
        tex.append(4 + i)
    obstacles = []
    for i, r in enumerate(d.get("obstacles", [])):
        x0, y0, x1, y1 = _num_list(origin, f"obstacles[{i}]", r, 4)
        if not (x1 > x0 and y1 > y0):
            raise WorldError(f"{origin}: obstacles[{i}] needs xmin < xmax and ymin < ymax, got {r}")
        obstacles.append((x0, y0, x1, y1))
        segs.extend(_rect_sides(x0, y0, x1, y1))
        tex.extend([100 + i] * 4)
    landmarks = []
    seen: set[int] = set()
    for i, lm in enumerate(d.get("landmarks", [])):
        if not isinstance(lm, dict) or set(lm) - {"id", "pos", "texture"} or "pos" not in lm:
            raise WorldError(f"{origin}: landmarks[{i}] needs pos (and optional id, texture), got {lm!r}")
        lid = lm.get("id", i)
        if not isinstance(lid, int) or lid in seen:
            raise WorldError(f"{origin}: landmarks[{i}].id={lid!r} must be a unique integer")
        seen.add(lid)
        x, y = _num_list(origin, f"landmarks[{i}].pos", lm["pos"], 2)
        if not (0 <= x <= w and 0 <= y <= h):
            raise WorldError(f"{origin}: landmarks[{i}].pos {lm['pos']} is outside the world {w}x{h}")
        landmarks.append(Landmark(lid, x, y, int(lm.get("texture", lid))))
    sources = []
    for i, s in enumerate(d.get("sources", [])):
        if not isinstance(s, dict) or set(s) - {"kind", "pos", "radius"} or "pos" not in s or "kind" not in s:
            raise WorldError(f"{origin}: sources[{i}] needs kind, pos (and optional radius), got {s!r}")
        if s["kind"] not in SOURCE_KINDS:
            raise WorldError(f"{origin}: sources[{i}].kind={s['kind']!r} not one of {SOURCE_KINDS}")
        x, y = _num_list(origin, f"sources[{i}].pos", s["pos"], 2)
        r = float(s.get("radius", 0.25))
        if r <= 0:
            raise WorldError(f"{origin}: sources[{i}].radius must be positive")
        sources.append(Source(s["kind"], x, y, r))
    start3 = (float(start[0]), float(start[1]), float(start[2]))
    world = World(name, (w, h), start3, np.array(segs, float).reshape(-1, 4), np.array(tex, int),
                  landmarks, sources, obstacles, wall_height, str(d.get("description", "")))
    world._enclosed = enclosed
    world._n_walls = len(walls)
    _validate_placement(world, origin, clearance)
    return world


def _wall_name(world: World, j: int) -> str:
    n_outer = 4 if world._enclosed else 0
    if j < n_outer:
        return ("south", "east", "north", "west")[j] + " outer wall"
    if j < n_outer + world._n_walls:
        return f"walls[{j - n_outer}]"
    return f"obstacles[{(j - n_outer - world._n_walls) // 4}]"


def _validate_placement(world: World, origin: str, clearance: float) -> None:
    x, y, _ = world.start
    w, h = world.size
    if not (0 < x < w and 0 < y < h):
        raise WorldError(f"{origin}: start {list(world.start)} is outside the world {w}x{h}")
    if world.inside_obstacle(np.array([[x, y]]))[0]:
        raise WorldError(f"{origin}: start {list(world.start)} is inside an obstacle")
    if len(world.segments) and clearance > 0:
        d = world.distance_to_segments(np.array([[x, y]]))[0]
        j = int(np.argmin(d))
        if d[j] < clearance:
            raise WorldError(f"{origin}: start {list(world.start)} is inside {_wall_name(world, j)} "
                             f"(clearance {d[j]:.3f} m < robot radius {clearance} m)")
    for i, s in enumerate(world.sources):
        if len(world.segments):
            d = world.distance_to_segments(np.array([[s.x, s.y]]))[0]
            j = int(np.argmin(d))
            if d[j] < s.radius:
                raise WorldError(f"{origin}: sources[{i}] ({s.kind} at {s.x}, {s.y}, radius {s.radius}) "
                                 f"overlaps {_wall_name(world, j)}")
        if world.inside_obstacle(np.array([[s.x, s.y]]))[0]:
            raise WorldError(f"{origin}: sources[{i}] ({s.kind}) is inside an obstacle")
