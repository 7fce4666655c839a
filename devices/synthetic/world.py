"""Procedural pedestrian streets as planar polygons, with exact ground heights.

World frame: x to the right of the main street's direction, y along it, z up (metres). The main
road runs along y centred on x = 0; raised sidewalks on both sides end at cross streets; each
intersection has a zebra crossing over the main road and one over the cross street, with curb
cuts (ramps) where the seed gives them. Buildings, gaps with grass or sunken yards (drop-offs),
poles, trees, bollards, bins, benches, barriers, parked cars and pedestrians fill the street.

Everything is a planar polygon with a label and a material, so the renderer can compute exact
metric depth per pixel; the sidewalk surface is also kept as planar cells so `ground_z(x, y)`
answers the true walking height anywhere (used for the route, the hazards and the tests).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from devices.labels import load_label_set

_L = load_label_set("assist")
ROAD, SIDEWALK, CURB, CROSSWALK = (_L.id_of(n) for n in ("road", "sidewalk", "curb", "crosswalk"))
TERRAIN, BUILDING, VEGETATION, POLE = (
    _L.id_of(n) for n in ("terrain", "building", "vegetation", "pole")
)
VEHICLE, PERSON, SKY, OBSTACLE = (_L.id_of(n) for n in ("vehicle", "person", "sky", "obstacle"))
SIGN = _L.id_of("sign")

CURB_STONE_M = 0.15  # width of the curb stone on top of the sidewalk edge
PAINT_M = 0.003  # thickness of road paint above the asphalt
MAX_VERTS = 8


@dataclass
class Poly:
    """A planar convex polygon. `axis_u`/`axis_v` span its texture coordinates (metres)."""

    verts: np.ndarray  # float64 Nx3 world
    label: int
    material: str
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    axis_u: np.ndarray | None = None
    axis_v: np.ndarray | None = None
    casts_shadow: bool = True
    #: Part of a closed solid with an outward normal: may be back-face culled.
    solid: bool = False

    def __post_init__(self) -> None:
        v = self.verts
        n = np.cross(v[1] - v[0], v[2] - v[0])
        k = 2
        while np.linalg.norm(n) < 1e-9 and k + 1 < len(v):
            k += 1
            n = np.cross(v[1] - v[0], v[k] - v[0])
        self.normal = n / (np.linalg.norm(n) or 1.0)
        if self.axis_u is None:
            if abs(self.normal[2]) > 0.7:  # horizontal-ish: texture in world x, y
                self.axis_u, self.axis_v = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
            else:  # vertical-ish: along the face and up
                along = np.cross([0.0, 0.0, 1.0], self.normal)
                self.axis_u = along / (np.linalg.norm(along) or 1.0)
                self.axis_v = np.array([0.0, 0.0, 1.0])
        elif self.axis_v is None:
            self.axis_v = np.cross(self.normal, self.axis_u)


@dataclass
class Cell:
    """A planar patch of walking surface: z = a*x + b*y + c over [x0, x1] x [y0, y1]."""

    x0: float
    x1: float
    y0: float
    y1: float
    a: float
    b: float
    c: float


@dataclass
class Hazard:
    """A height step on the route: where it is and how big (positive = up)."""

    s_m: float  # distance along the route
    x: float
    y: float
    step_m: float
    kind: str  # "curb" (road <-> sidewalk) or "step" (elsewhere)


@dataclass
class StreetParams:
    road_w: float
    sidewalk_w: float
    curb_h: float
    block_len: float
    cross_w: float
    route_u: float  # walking line: distance from the curb line into the sidewalk


@dataclass
class World:
    params: StreetParams
    polys: list[Poly] = field(default_factory=list)
    cells: list[Cell] = field(default_factory=list)
    #: Main-road y intervals taken by cross streets (no lane lines there).
    intersections: list[tuple[float, float]] = field(default_factory=list)
    #: Crossing plans per intersection: (y_main_crosswalk_centre, ramps_main, ramps_cross).
    crossings: list[tuple[float, float, bool, bool]] = field(default_factory=list)
    #: In-path obstacles on sidewalks the route must step around: (side, y, u).
    in_path: list[tuple[int, float, float]] = field(default_factory=list)
    y_min: float = 0.0
    y_max: float = 0.0

    def add(self, poly: Poly) -> None:
        self.polys.append(poly)

    def ground_z(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """True walking-surface height at world (x, y); 0 (asphalt) outside every cell."""
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        z = np.zeros(np.broadcast(x, y).shape)
        for c in self.cells:
            inside = (x >= c.x0) & (x <= c.x1) & (y >= c.y0) & (y <= c.y1)
            if np.any(inside):
                z = np.where(inside, c.a * x + c.b * y + c.c, z)
        return z

    def solid_from(self, start: int, center: tuple[float, float, float]) -> None:
        """Mark polygons added since `start` as one closed solid; orient normals outwards."""
        c = np.asarray(center, float)
        for poly in self.polys[start:]:
            poly.solid = True
            if poly.normal @ (poly.verts.mean(axis=0) - c) < 0:
                poly.normal = -poly.normal

    def finalize(self) -> None:
        """Pack polygon attributes into arrays for fast culling and projection."""
        self.centers = np.array([p.verts.mean(axis=0) for p in self.polys])
        self.radii = np.array(
            [np.linalg.norm(p.verts - p.verts.mean(axis=0), axis=1).max() for p in self.polys]
        )
        self.nverts = np.array([len(p.verts) for p in self.polys], np.int32)
        self.verts_pad = np.zeros((len(self.polys), MAX_VERTS, 3))
        for k, p in enumerate(self.polys):
            self.verts_pad[k, : len(p.verts)] = p.verts
            self.verts_pad[k, len(p.verts) :] = p.verts[-1]
        self.solid = np.array([p.solid for p in self.polys], bool)


# ---------------------------------------------------------------------------------------------
# Builders


def quad(
    p0: Sequence[float],
    p1: Sequence[float],
    p2: Sequence[float],
    p3: Sequence[float],
    label: int,
    material: str,
    tint: Sequence[float] = (1.0, 1.0, 1.0),
    axis_u: Sequence[float] | None = None,
    shadow: bool = True,
) -> Poly:
    return face([p0, p1, p2, p3], label, material, tint, axis_u, shadow)


def face(
    points: Sequence[Sequence[float]],
    label: int,
    material: str,
    tint: Sequence[float] = (1.0, 1.0, 1.0),
    axis_u: Sequence[float] | None = None,
    shadow: bool = True,
) -> Poly:
    """A planar polygon from 3+ points (repeated consecutive points are dropped)."""
    verts = np.array(points, float)
    keep = [0] + [i for i in range(1, len(verts)) if np.linalg.norm(verts[i] - verts[i - 1]) > 1e-9]
    verts = verts[keep]
    if len(verts) > 3 and np.linalg.norm(verts[-1] - verts[0]) < 1e-9:
        verts = verts[:-1]
    au = None if axis_u is None else np.asarray(axis_u, float)
    t = (float(tint[0]), float(tint[1]), float(tint[2]))
    return Poly(verts, label, material, t, au, None, shadow)


def box(
    world: World,
    x0: float,
    x1: float,
    y0: float,
    y1: float,
    z0: float,
    z1: float,
    label: int,
    material: str,
    tint: tuple[float, float, float] = (1, 1, 1),
    top_material: str | None = None,
    bottom: bool = False,
) -> None:
    """An axis-aligned box: four sides and a top (and a bottom for floating boxes)."""
    x0, x1 = min(x0, x1), max(x0, x1)
    start = len(world.polys)
    c = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    for (ax, ay), (bx, by) in zip(c, c[1:] + c[:1], strict=True):
        world.add(
            quad((ax, ay, z0), (bx, by, z0), (bx, by, z1), (ax, ay, z1), label, material, tint)
        )
    world.add(face([(x, y, z1) for x, y in c], label, top_material or material, tint))
    if bottom:
        world.add(face([(x, y, z0) for x, y in c], label, material, tint))
    world.solid_from(start, ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2))


def prism(
    world: World,
    x: float,
    y: float,
    r: float,
    z0: float,
    z1: float,
    label: int,
    material: str,
    tint: tuple[float, float, float] = (1, 1, 1),
    sides: int = 8,
    top: bool = True,
) -> None:
    """A vertical n-gon prism (poles, trunks, people, canopies)."""
    start = len(world.polys)
    ang = np.linspace(0, 2 * math.pi, sides, endpoint=False)
    pts = [(x + r * math.cos(a), y + r * math.sin(a)) for a in ang]
    for (ax, ay), (bx, by) in zip(pts, pts[1:] + pts[:1], strict=True):
        world.add(
            quad((ax, ay, z0), (bx, by, z0), (bx, by, z1), (ax, ay, z1), label, material, tint)
        )
    if top:
        world.add(Poly(np.array([(px, py, z1) for px, py in pts]), label, material, tint))
    world.solid_from(start, (x, y, (z0 + z1) / 2))


FACADE_TINTS = [
    (0.92, 0.86, 0.74),
    (0.85, 0.85, 0.82),
    (0.72, 0.42, 0.34),
    (0.95, 0.90, 0.62),
    (0.70, 0.78, 0.85),
    (0.60, 0.58, 0.55),
    (0.88, 0.72, 0.60),
    (0.95, 0.95, 0.93),
]
CAR_TINTS = [
    (0.8, 0.1, 0.1),
    (0.1, 0.2, 0.6),
    (0.85, 0.85, 0.85),
    (0.12, 0.12, 0.12),
    (0.5, 0.5, 0.52),
    (0.9, 0.9, 0.92),
    (0.1, 0.35, 0.2),
    (0.7, 0.55, 0.2),
]
CLOTH_TINTS = [
    (0.15, 0.15, 0.2),
    (0.6, 0.1, 0.1),
    (0.2, 0.3, 0.6),
    (0.8, 0.75, 0.6),
    (0.3, 0.5, 0.3),
    (0.9, 0.9, 0.9),
    (0.5, 0.35, 0.25),
    (0.8, 0.5, 0.1),
]
SKIN_TINTS = [(0.95, 0.8, 0.7), (0.75, 0.55, 0.42), (0.45, 0.32, 0.24), (0.9, 0.72, 0.58)]


def _pick(
    rng: np.random.Generator, options: list[tuple[float, float, float]]
) -> tuple[float, float, float]:
    base = options[int(rng.integers(len(options)))]
    jitter = rng.uniform(0.9, 1.1, 3)
    r, g, b = (float(min(1.0, c * j)) for c, j in zip(base, jitter, strict=True))
    return (r, g, b)


def build_world(seed: int, length_m: float) -> World:
    """A street of at least `length_m` metres of walking from y = 0, determined by `seed`."""
    rng = np.random.default_rng(seed)
    params = StreetParams(
        road_w=float(rng.uniform(6.5, 11.0)),
        sidewalk_w=float(rng.uniform(3.0, 4.6)),
        curb_h=float(rng.uniform(0.10, 0.20)),
        block_len=float(rng.uniform(40.0, 70.0)),
        cross_w=float(rng.uniform(7.0, 10.0)),
        route_u=0.0,
    )
    params.route_u = float(rng.uniform(1.7, params.sidewalk_w - 1.3))
    world = World(params=params)
    half = params.road_w / 2.0
    y = -35.0
    world.y_min = y
    # Blocks and cross streets until the street is long enough for the walk plus a view ahead.
    blocks: list[tuple[float, float]] = []
    while y < length_m + 40.0:
        blen = params.block_len * float(rng.uniform(0.8, 1.2))
        blocks.append((y, y + blen))
        y += blen + params.cross_w
    world.y_max = y + 60.0
    for _ya, yb in blocks:
        world.intersections.append((yb, yb + params.cross_w))
        cw_w = float(rng.uniform(3.0, 4.0))
        cw_c = yb - float(rng.uniform(1.6, 2.5)) - cw_w / 2.0
        ramps_main = bool(rng.random() < 0.65)
        ramps_cross = bool(rng.random() < 0.6)
        world.crossings.append((cw_c, cw_w, ramps_main, ramps_cross))
    # Road surfaces: the main road in 10 m tiles, the cross streets out to 70 m each side.
    y0 = world.y_min
    while y0 < world.y_max:
        y1 = min(y0 + 10.0, world.y_max)
        world.add(
            quad((-half, y0, 0), (half, y0, 0), (half, y1, 0), (-half, y1, 0), ROAD, "road_main")
        )
        y0 = y1
    for yb, yc in world.intersections:
        for s in (1, -1):
            for x0 in np.arange(half, half + 70.0, 10.0):
                xa, xb = s * x0, s * min(x0 + 10.0, half + 70.0)
                world.add(quad((xa, yb, 0), (xb, yb, 0), (xb, yc, 0), (xa, yc, 0), ROAD, "road"))
            # a facade closing the view down the cross street
            box(
                world,
                s * (half + 70.0),
                s * (half + 75.0),
                yb - 20.0,
                yc + 20.0,
                0.0,
                float(rng.uniform(10, 20)),
                BUILDING,
                "facade",
                _pick(rng, FACADE_TINTS),
            )
    # A facade far ahead so the road does not end in empty sky.
    box(
        world,
        -half - 40.0,
        half + 40.0,
        world.y_max,
        world.y_max + 5.0,
        0.0,
        18.0,
        BUILDING,
        "facade",
        _pick(rng, FACADE_TINTS),
    )
    # Crosswalk paint.
    for (yb, yc), (cw_c, cw_w, _rm, _rc) in zip(world.intersections, world.crossings, strict=True):
        ya_, yb_ = cw_c - cw_w / 2, cw_c + cw_w / 2
        world.add(
            quad(
                (-half, ya_, PAINT_M),
                (half, ya_, PAINT_M),
                (half, yb_, PAINT_M),
                (-half, yb_, PAINT_M),
                CROSSWALK,
                "zebra",
                axis_u=(1, 0, 0),
                shadow=False,
            )
        )
        for s in (1, -1):
            u0, u1 = params.route_u - 1.6, params.route_u + 1.6
            xa, xb = sorted((s * (half + u0), s * (half + u1)))
            world.add(
                quad(
                    (xa, yb, PAINT_M),
                    (xb, yb, PAINT_M),
                    (xb, yc, PAINT_M),
                    (xa, yc, PAINT_M),
                    CROSSWALK,
                    "zebra",
                    axis_u=(0, 1, 0),
                    shadow=False,
                )
            )
    for s in (1, -1):
        for k, (ya, yb) in enumerate(blocks):
            cw_c, cw_w, ramps_main, ramps_cross = world.crossings[k]
            prev_ramps_cross = world.crossings[k - 1][3] if k > 0 else False
            _sidewalk_block(
                world,
                rng,
                s,
                ya,
                yb,
                (cw_c, cw_w, ramps_main),
                ramps_cross,
                prev_ramps_cross,
                k == 0,
            )
            _buildings(world, rng, s, ya, yb)
            _furniture(world, rng, s, ya, yb, (cw_c, cw_w))
            _parked_cars(world, rng, s, ya, yb, cw_c - cw_w / 2 - 2.0)
    world.finalize()
    return world


def _sidewalk_block(
    world: World,
    rng: np.random.Generator,
    s: int,
    ya: float,
    yb: float,
    main_cw: tuple[float, float, bool],
    ramp_end: bool,
    ramp_start: bool,
    first: bool,
) -> None:
    """One raised sidewalk block on side s as planar cells with curb faces and ramps."""
    p = world.params
    half, W, h = p.road_w / 2.0, p.sidewalk_w, p.curb_h
    ramp_len = float(rng.uniform(1.0, 1.5))
    cw_c, cw_w, ramps_main = main_cw
    cw0, cw1 = cw_c - cw_w / 2, cw_c + cw_w / 2
    uc0, uc1 = p.route_u - 1.5, p.route_u + 1.5
    # A raised forecourt (steps up, then down) on some blocks, away from the ends.
    raised: tuple[float, float, float] | None = None
    if rng.random() < 0.55 and yb - ya > 30:
        r0 = ya + float(rng.uniform(0.25, 0.45)) * (yb - ya)
        r1 = r0 + float(rng.uniform(6.0, 12.0))
        if first and r0 < 8.0:
            r0, r1 = r0 + 10.0, r1 + 10.0
        raised = (r0, min(r1, yb - 12.0), float(rng.uniform(0.12, 0.2)))
    ys = {ya, yb, ya + CURB_STONE_M, yb - CURB_STONE_M}
    us = {0.0, CURB_STONE_M, W}
    if ramps_main:
        ys |= {cw0, cw1}
        us |= {ramp_len}
    if ramp_end or ramp_start:
        us |= {uc0, uc1}
        ys |= ({yb - ramp_len} if ramp_end else set()) | ({ya + ramp_len} if ramp_start else set())
    if raised is not None:
        ys |= {raised[0], raised[1]}
    ys_l, us_l = sorted(ys), sorted(us)

    def plane(u: float, y: float) -> tuple[float, float, float, str]:
        """(a_u, b_y, c) of z = a_u*u + b_y*y + c for the cell containing (u, y), and its kind."""
        base = h + (raised[2] if raised and raised[0] <= y <= raised[1] else 0.0)
        if ramps_main and cw0 <= y <= cw1 and u < ramp_len:
            return base / ramp_len, 0.0, 0.0, "ramp"
        if ramp_end and uc0 <= u <= uc1 and y > yb - ramp_len:
            return 0.0, -base / ramp_len, base * yb / ramp_len, "ramp"
        if ramp_start and uc0 <= u <= uc1 and y < ya + ramp_len:
            return 0.0, base / ramp_len, -base * ya / ramp_len, "ramp"
        edge = u < CURB_STONE_M or y < ya + CURB_STONE_M or y > yb - CURB_STONE_M
        return 0.0, 0.0, base, "curb" if edge else "flat"

    def to_world(u: float, y: float, z: float) -> tuple[float, float, float]:
        return (s * (half + u), y, z)

    cells: dict[tuple[int, int], tuple[float, float, float, str]] = {}
    for i in range(len(us_l) - 1):
        for j in range(len(ys_l) - 1):
            u0, u1, y0, y1 = us_l[i], us_l[i + 1], ys_l[j], ys_l[j + 1]
            a, b, c, kind = plane((u0 + u1) / 2, (y0 + y1) / 2)
            cells[i, j] = (a, b, c, kind)
            label = CURB if kind == "curb" else SIDEWALK
            mat = "curbstone" if kind == "curb" else "paving"
            corners = ((u0, y0), (u1, y0), (u1, y1), (u0, y1))
            world.add(face([to_world(u, y, a * u + b * y + c) for u, y in corners], label, mat))
            # walking-surface cell in world coordinates: u = s*x - half
            xa, xb = sorted((s * (half + u0), s * (half + u1)))
            world.cells.append(Cell(xa, xb, y0, y1, s * a, b, c - a * half))

    def zc(i: int, j: int, u: float, y: float) -> float:
        a, b, c, _ = cells[i, j]
        return a * u + b * y + c

    def side(
        p0: tuple[float, float, float],
        p1: tuple[float, float, float],
        z0a: float,
        z0b: float,
        label: int,
    ) -> None:
        """Vertical face over the edge p0-p1 between heights (z0a -> p0.z, z0b -> p1.z)."""
        if abs(p0[2] - z0a) < 1e-6 and abs(p1[2] - z0b) < 1e-6:
            return
        world.add(quad((p0[0], p0[1], z0a), (p1[0], p1[1], z0b), p1, p0, label, "curbstone"))

    nu, ny = len(us_l) - 1, len(ys_l) - 1
    for i in range(nu):
        for j in range(ny):
            u0, u1, y0, y1 = us_l[i], us_l[i + 1], ys_l[j], ys_l[j + 1]
            # faces between neighbours along u (edge at u1) and along y (edge at y1)
            if i + 1 < nu:
                za = zc(i, j, u1, y0), zc(i, j, u1, y1)
                zb = zc(i + 1, j, u1, y0), zc(i + 1, j, u1, y1)
                lo, hi = (za, zb) if za[0] + za[1] <= zb[0] + zb[1] else (zb, za)
                side(to_world(u1, y0, hi[0]), to_world(u1, y1, hi[1]), lo[0], lo[1], CURB)
            if j + 1 < ny:
                za = zc(i, j, u0, y1), zc(i, j, u1, y1)
                zb = zc(i, j + 1, u0, y1), zc(i, j + 1, u1, y1)
                lo, hi = (za, zb) if za[0] + za[1] <= zb[0] + zb[1] else (zb, za)
                side(to_world(u0, y1, hi[0]), to_world(u1, y1, hi[1]), lo[0], lo[1], CURB)
    # Boundary faces: towards the road (u = 0) and the cross streets (y = ya, yb).
    for j in range(ny):
        y0, y1 = ys_l[j], ys_l[j + 1]
        side(
            to_world(0.0, y0, zc(0, j, 0.0, y0)),
            to_world(0.0, y1, zc(0, j, 0.0, y1)),
            0.0,
            0.0,
            CURB,
        )
        side(
            to_world(W, y0, zc(nu - 1, j, W, y0)),
            to_world(W, y1, zc(nu - 1, j, W, y1)),
            0.0,
            0.0,
            BUILDING,
        )
    for i in range(nu):
        u0, u1 = us_l[i], us_l[i + 1]
        side(to_world(u0, ya, zc(i, 0, u0, ya)), to_world(u1, ya, zc(i, 0, u1, ya)), 0.0, 0.0, CURB)
        side(
            to_world(u0, yb, zc(i, ny - 1, u0, yb)),
            to_world(u1, yb, zc(i, ny - 1, u1, yb)),
            0.0,
            0.0,
            CURB,
        )


def _buildings(world: World, rng: np.random.Generator, s: int, ya: float, yb: float) -> None:
    """Facades behind the sidewalk, with gaps of grass or sunken yards (drop-offs)."""
    p = world.params
    x_in = p.road_w / 2.0 + p.sidewalk_w
    h = p.curb_h
    y = ya
    while y < yb - 1.0:
        if rng.random() < 0.25:
            w = float(min(rng.uniform(4.0, 12.0), yb - y))
            depth = float(rng.uniform(6.0, 12.0))
            xa, xb = sorted((s * x_in, s * (x_in + depth)))
            sunken = rng.random() < 0.35
            z = -float(rng.uniform(0.6, 1.2)) if sunken else h
            world.add(
                quad((xa, y, z), (xb, y, z), (xb, y + w, z), (xa, y + w, z), TERRAIN, "grass")
            )
            if sunken:  # retaining wall from the yard up to the sidewalk, and side walls
                world.add(
                    quad(
                        (s * x_in, y, z),
                        (s * x_in, y + w, z),
                        (s * x_in, y + w, h),
                        (s * x_in, y, h),
                        BUILDING,
                        "concrete",
                    )
                )
                for yy in (y, y + w):
                    world.add(
                        quad(
                            (xa, yy, z), (xb, yy, z), (xb, yy, h), (xa, yy, h), BUILDING, "concrete"
                        )
                    )
            else:
                for _ in range(int(rng.integers(0, 3))):
                    bx = s * (x_in + float(rng.uniform(0.8, depth - 1.0)))
                    by = y + float(rng.uniform(0.8, max(1.0, w - 0.8)))
                    r = float(rng.uniform(0.4, 0.9))
                    prism(
                        world,
                        bx,
                        by,
                        r,
                        h,
                        h + float(rng.uniform(0.5, 1.3)),
                        VEGETATION,
                        "leaves",
                        sides=7,
                    )
            wx = s * (x_in + depth)
            box(world, wx, wx + s * 0.3, y, y + w, z, h + 2.5, BUILDING, "concrete")
            y += w
            continue
        w = float(min(rng.uniform(8.0, 25.0), yb - y))
        height = float(rng.uniform(5.0, 22.0))
        depth = float(rng.uniform(8.0, 15.0))
        xa, xb = sorted((s * x_in, s * (x_in + depth)))
        box(
            world,
            xa,
            xb,
            y,
            y + w,
            0.0,
            height,
            BUILDING,
            "facade",
            _pick(rng, FACADE_TINTS),
            top_material="roof",
        )
        y += w


def _furniture(
    world: World, rng: np.random.Generator, s: int, ya: float, yb: float, cw: tuple[float, float]
) -> None:
    """Poles, trees, bollards, bins, benches, barriers and pedestrians on one sidewalk block."""
    p = world.params
    half, W = p.road_w / 2.0, p.sidewalk_w

    def xw(u: float) -> float:
        return s * (half + u)

    def top(x: float, y: float) -> float:
        return float(world.ground_z(np.array(x), np.array(y)))

    cw_c, cw_w = cw
    # Street lights with an arm over the road.
    y = ya + float(rng.uniform(3, 10))
    while y < yb - 3:
        x = xw(0.45)
        z0 = top(x, y)
        ph = float(rng.uniform(5.0, 7.0))
        prism(world, x, y, 0.08, z0, z0 + ph, POLE, "metal", sides=6)
        box(
            world,
            x,
            x - s * 1.6,
            y - 0.05,
            y + 0.05,
            z0 + ph - 0.12,
            z0 + ph,
            POLE,
            "metal",
            bottom=True,
        )
        box(
            world,
            x - s * 1.3,
            x - s * 1.7,
            y - 0.15,
            y + 0.15,
            z0 + ph - 0.25,
            z0 + ph - 0.12,
            POLE,
            "metal",
            bottom=True,
        )
        y += float(rng.uniform(18, 30))
    # Trees in the furniture zone.
    y = ya + float(rng.uniform(5, 12))
    while y < yb - 5:
        if rng.random() < 0.6 and abs(y - cw_c) > cw_w:
            x = xw(float(rng.uniform(0.8, 1.0)))
            z0 = top(x, y)
            prism(world, x, y, 0.14, z0, z0 + 2.6, VEGETATION, "bark", sides=6)
            prism(
                world,
                x,
                y,
                float(rng.uniform(1.3, 2.0)),
                z0 + 2.3,
                z0 + float(rng.uniform(4.5, 6.5)),
                VEGETATION,
                "leaves",
                sides=8,
            )
        y += float(rng.uniform(8, 14))
    # Sign poles with plates.
    for _ in range(int(rng.integers(1, 4))):
        y = float(rng.uniform(ya + 3, yb - 3))
        x = xw(0.35)
        z0 = top(x, y)
        prism(world, x, y, 0.035, z0, z0 + 2.7, POLE, "metal", sides=5)
        box(
            world,
            x - 0.04 * s,
            x - 0.08 * s,
            y - 0.3,
            y + 0.3,
            z0 + 2.0,
            z0 + 2.6,
            SIGN,
            "sign",
            _pick(rng, [(0.9, 0.9, 0.95), (0.2, 0.3, 0.8), (0.85, 0.15, 0.1)]),
            bottom=True,
        )
    # Bollards at the crosswalk ramps.
    for yy in (cw_c - cw_w / 2 - 0.4, cw_c + cw_w / 2 + 0.4):
        x = xw(0.35)
        prism(world, x, yy, 0.1, top(x, yy), top(x, yy) + 0.9, OBSTACLE, "metal_dark", sides=8)
    # Bins and benches near the building line.
    for _ in range(int(rng.integers(1, 4))):
        y = float(rng.uniform(ya + 4, yb - 4))
        x = xw(W - float(rng.uniform(0.3, 0.6)))
        z0 = top(x, y)
        if rng.random() < 0.5:
            box(
                world,
                x - 0.25,
                x + 0.25,
                y - 0.25,
                y + 0.25,
                z0,
                z0 + 1.0,
                OBSTACLE,
                "plastic",
                _pick(rng, [(0.2, 0.4, 0.2), (0.3, 0.3, 0.3), (0.6, 0.5, 0.1)]),
            )
        else:
            box(
                world,
                x - 0.25,
                x + 0.25,
                y - 0.8,
                y + 0.8,
                z0 + 0.4,
                z0 + 0.48,
                OBSTACLE,
                "wood",
                bottom=True,
            )
            box(
                world,
                x + 0.2 * s,
                x + 0.26 * s,
                y - 0.8,
                y + 0.8,
                z0 + 0.48,
                z0 + 0.9,
                OBSTACLE,
                "wood",
            )
            for yy in (y - 0.7, y + 0.7):
                box(
                    world,
                    x - 0.2,
                    x + 0.2,
                    yy - 0.04,
                    yy + 0.04,
                    z0,
                    z0 + 0.4,
                    OBSTACLE,
                    "metal_dark",
                )
    # An obstacle standing in the walking line on some blocks (the route steps around it).
    if rng.random() < 0.5 and yb - ya > 35:
        y = float(rng.uniform(ya + 15, yb - 15))
        u = p.route_u + float(rng.uniform(-0.3, 0.3))
        x = xw(u)
        z0 = top(x, y)
        if rng.random() < 0.5:  # construction barrier across the walking line
            box(
                world,
                xw(u - 0.7),
                xw(u + 0.7),
                y - 0.1,
                y + 0.1,
                z0 + 0.05,
                z0 + 1.0,
                OBSTACLE,
                "barrier",
            )
            for uu in (u - 0.65, u + 0.65):
                box(
                    world,
                    xw(uu - 0.04),
                    xw(uu + 0.04),
                    y - 0.25,
                    y + 0.25,
                    z0,
                    z0 + 0.05,
                    OBSTACLE,
                    "metal_dark",
                )
        else:  # a planter
            box(
                world,
                xw(u - 0.5),
                xw(u + 0.5),
                y - 0.5,
                y + 0.5,
                z0,
                z0 + 0.6,
                OBSTACLE,
                "concrete",
            )
            prism(world, x, y, 0.45, z0 + 0.6, z0 + 1.2, VEGETATION, "leaves", sides=7)
        world.in_path.append((s, y, u))
    # Pedestrians, away from the walking line.
    for _ in range(int(rng.integers(0, 4))):
        y = float(rng.uniform(ya + 3, yb - 3))
        u = float(
            rng.choice(
                [
                    rng.uniform(0.4, max(0.5, p.route_u - 0.9)),
                    rng.uniform(min(W - 0.4, p.route_u + 0.9), W - 0.3),
                ]
            )
        )
        _person(world, rng, xw(u), y, top(xw(u), y))


def _person(world: World, rng: np.random.Generator, x: float, y: float, z0: float) -> None:
    tall = float(rng.uniform(1.55, 1.9))
    cloth, legs, skin = _pick(rng, CLOTH_TINTS), _pick(rng, CLOTH_TINTS), _pick(rng, SKIN_TINTS)
    for dx in (-0.1, 0.1):
        prism(world, x + dx, y, 0.08, z0, z0 + 0.47 * tall, PERSON, "cloth", legs, sides=6)
    prism(world, x, y, 0.2, z0 + 0.47 * tall, z0 + 0.83 * tall, PERSON, "cloth", cloth, sides=8)
    prism(world, x, y, 0.1, z0 + 0.85 * tall, z0 + tall, PERSON, "skin", skin, sides=7)


def _parked_cars(
    world: World, rng: np.random.Generator, s: int, ya: float, yb: float, y_stop: float
) -> None:
    p = world.params
    half = p.road_w / 2.0
    y = ya + float(rng.uniform(2, 8))
    while y < min(yb, y_stop) - 5.0:
        if rng.random() < 0.55:
            length, width = float(rng.uniform(4.0, 4.8)), float(rng.uniform(1.7, 1.9))
            xc = s * (half - 0.25 - width / 2)
            xa, xb = xc - width / 2, xc + width / 2
            tint = _pick(rng, CAR_TINTS)
            box(world, xa, xb, y, y + length, 0.3, 0.95, VEHICLE, "carpaint", tint, bottom=True)
            box(
                world,
                xa + 0.1,
                xb - 0.1,
                y + 0.9,
                y + length - 1.1,
                0.95,
                1.45,
                VEHICLE,
                "glass",
                top_material="carpaint",
            )
            box(world, xa + 0.05, xb - 0.05, y + 0.5, y + length - 0.5, 0.0, 0.3, VEHICLE, "tyre")
        y += float(rng.uniform(5.2, 7.0))
