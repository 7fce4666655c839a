"""CPU renderer for the synthetic street: exact depth, labels and shaded colour.

Why this design: every surface in the world is a planar polygon, so each polygon is filled in
screen space with OpenCV (`fillPoly`, C speed) and its pixels get their depth from the exact
ray-plane intersection z = d / (n . r), not from interpolation. A numpy z-buffer keeps the
nearest. This gives metric depth exact to float precision (the geometry tests rely on it) at
10+ frames/s at 320x240 on one core, with no GPU, OpenGL context or extra dependency. Shadows
use the same rasteriser as an orthographic shadow map from the sun, cached while the walker
stays near its centre. Shading: mip-mapped procedural textures, Lambert sun + sky ambient,
road paint, a sky with sun glow and aerial haze.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from devices.frame import Intrinsics
from devices.synthetic.textures import Texture, make_textures, sample
from devices.synthetic.world import SKY, World

NEAR_M = 0.05
FAR_SMALL_M = 60.0  # cull objects under 3 m radius beyond this
FAR_LARGE_M = 220.0
SUBPIXEL_BITS = 4


@dataclass
class Lighting:
    sun: np.ndarray  # unit vector towards the sun
    sun_intensity: float
    ambient: float
    sky_zenith: np.ndarray
    sky_horizon: np.ndarray
    overcast: bool


def random_lighting(rng: np.random.Generator) -> Lighting:
    overcast = bool(rng.random() < 0.2)
    elev = math.radians(float(rng.uniform(15.0, 70.0)))
    azim = float(rng.uniform(0, 2 * math.pi))
    sun = np.array(
        [math.cos(elev) * math.sin(azim), math.cos(elev) * math.cos(azim), math.sin(elev)]
    )
    if overcast:
        return Lighting(
            sun, 0.6, 1.4, np.array([0.72, 0.74, 0.78]), np.array([0.85, 0.86, 0.88]), True
        )
    return Lighting(
        sun,
        float(rng.uniform(2.6, 3.4)),
        float(rng.uniform(0.5, 0.8)),
        np.array([0.22, 0.42, 0.85]) * float(rng.uniform(0.85, 1.15)),
        np.array([0.72, 0.8, 0.92]),
        False,
    )


def _clip(poly: np.ndarray, axis: int, value: float, keep_greater: bool) -> np.ndarray:
    """Sutherland-Hodgman clip of an Nx(2|3) polygon against one axis-aligned plane."""
    if len(poly) == 0:
        return poly
    side = (poly[:, axis] >= value) if keep_greater else (poly[:, axis] <= value)
    if side.all():
        return poly
    if not side.any():
        return poly[:0]
    out = []
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        ina, inb = side[i], side[(i + 1) % n]
        if ina:
            out.append(a)
        if ina != inb:
            t = (value - a[axis]) / (b[axis] - a[axis])
            out.append(a + t * (b - a))
    return np.array(out)


class Rasterizer:
    """Fills planar polygons into a depth buffer and a polygon-id buffer."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.depth = np.empty((height, width), np.float32)
        self.pid = np.empty((height, width), np.int32)
        self._mask = np.zeros((height, width), np.uint8)

    def clear(self) -> None:
        self.depth.fill(np.inf)
        self.pid.fill(-1)

    def guard_clip(self, pts: np.ndarray) -> np.ndarray:
        """Clip a screen polygon to a guard band around the image (keeps fillPoly in int range)."""
        W, H = self.width, self.height
        guard = 4.0 * max(W, H)
        p = pts
        for axis, lim in ((0, -guard), (1, -guard)):
            p = _clip(p, axis, lim, True)
        for axis, lim in ((0, W + guard), (1, H + guard)):
            p = _clip(p, axis, lim, False)
        return p

    def cover(self, pts: np.ndarray) -> tuple[int, int, int, int, np.ndarray] | None:
        """Pixels whose centres a screen polygon covers: its clipped bbox and a boolean mask."""
        W, H = self.width, self.height
        x0 = max(math.floor(pts[:, 0].min()), 0)
        x1 = min(math.ceil(pts[:, 0].max()) + 1, W)
        y0 = max(math.floor(pts[:, 1].min()), 0)
        y1 = min(math.ceil(pts[:, 1].max()) + 1, H)
        if x0 >= x1 or y0 >= y1:
            return None
        mask = self._mask[y0:y1, x0:x1]
        mask.fill(0)
        q = np.rint((pts - (x0, y0)) * (1 << SUBPIXEL_BITS)).astype(np.int32)
        cv2.fillPoly(mask, [q], 1, lineType=cv2.LINE_8, shift=SUBPIXEL_BITS)
        inside = mask.view(bool)
        if not inside.any():
            return None
        return y0, y1, x0, x1, inside

    def fill_max(self, pts: np.ndarray, depth_fn: object, index: int) -> None:
        """Fill keeping the largest depth value (shadow map: the surface nearest the sun)."""
        pts = self.guard_clip(pts)
        if len(pts) < 3:
            return
        box = self.cover(pts)
        if box is None:
            return
        y0, y1, x0, x1, inside = box
        z = depth_fn(y0, y1, x0, x1)  # type: ignore[operator]
        zb = self.depth[y0:y1, x0:x1]
        upd = inside & (z > zb)
        zb[upd] = z[upd]
        self.pid[y0:y1, x0:x1][upd] = index


class ShadowMap:
    """Orthographic depth map along the sun direction over a square region of the world."""

    def __init__(
        self, world: World, lighting: Lighting, size_px: int = 768, extent_m: float = 80.0
    ) -> None:
        self.world = world
        self.l = lighting.sun
        up = np.array([0.0, 0.0, 1.0]) if abs(self.l[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
        self.e1 = np.cross(up, self.l)
        self.e1 /= np.linalg.norm(self.e1)
        self.e2 = np.cross(self.l, self.e1)
        self.size = size_px
        self.extent = extent_m
        self.res = extent_m / size_px
        self.center: np.ndarray | None = None
        self.raster = Rasterizer(size_px, size_px)
        self.origin = np.zeros(2)

    def ensure(self, position: np.ndarray) -> None:
        if (
            self.center is not None
            and np.linalg.norm(position[:2] - self.center[:2]) < self.extent / 5
        ):
            return
        self.center = position.copy()
        ab = np.array([position @ self.e1, position @ self.e2])
        self.origin = ab - self.extent / 2
        self.raster.clear()
        self.raster.depth.fill(-np.inf)
        world = self.world
        near = (
            np.linalg.norm(world.centers[:, :2] - position[:2], axis=1) - world.radii < self.extent
        )
        a_px = (np.arange(self.size) + 0.5) * self.res + self.origin[0]
        b_px = (np.arange(self.size) + 0.5) * self.res + self.origin[1]
        for k in np.nonzero(near)[0]:
            poly = world.polys[k]
            if not poly.casts_shadow:
                continue
            n = poly.normal
            nl = float(n @ self.l)
            if abs(nl) < 1e-3:
                continue
            d = float(n @ poly.verts[0])
            n1, n2 = float(n @ self.e1), float(n @ self.e2)
            pts = np.stack(
                [
                    (poly.verts @ self.e1 - self.origin[0]) / self.res - 0.5,
                    (poly.verts @ self.e2 - self.origin[1]) / self.res - 0.5,
                ],
                axis=1,
            )

            def depth_fn(
                y0: int,
                y1: int,
                x0: int,
                x1: int,
                d: float = d,
                n1: float = n1,
                n2: float = n2,
                nl: float = nl,
            ) -> np.ndarray:
                return ((d - n1 * a_px[None, x0:x1] - n2 * b_px[y0:y1, None]) / nl).astype(
                    np.float32
                )

            self.raster.fill_max(pts, depth_fn, int(k))
        self.padded = np.pad(self.raster.depth, 1, constant_values=-np.inf)

    def lit(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Sun visibility 0-1 of world points (Nx3) with normals, 2x2 percentage-closer filtered.

        The bias grows with the slope of the surface to the sun (no acne on grazing walls).
        Outside the map everything is lit (the padded border holds -inf).
        """
        a = (points @ self.e1.astype(np.float32) - np.float32(self.origin[0])) / np.float32(
            self.res
        ) + np.float32(0.5)
        b = (points @ self.e2.astype(np.float32) - np.float32(self.origin[1])) / np.float32(
            self.res
        ) + np.float32(0.5)
        t = points @ self.l.astype(np.float32)
        cos_l = np.clip(normals @ self.l.astype(np.float32), 0.05, 1.0)
        thresh = (
            t + np.float32(0.04) + np.float32(1.5 * self.res) * np.sqrt(1 - cos_l * cos_l) / cos_l
        )
        np.clip(a, 0, self.size, out=a)
        np.clip(b, 0, self.size, out=b)
        a0, b0 = np.floor(a), np.floor(b)
        fa, fb = a - a0, b - b0
        stride = self.size + 2
        flat = a0.astype(np.int64) + b0.astype(np.int64) * stride
        pad = self.padded.ravel()
        out = (1 - fa) * (1 - fb) * (thresh >= pad.take(flat))
        out += fa * (1 - fb) * (thresh >= pad.take(flat + 1))
        out += (1 - fa) * fb * (thresh >= pad.take(flat + stride))
        out += fa * fb * (thresh >= pad.take(flat + stride + 1))
        return out.astype(np.float32)


@dataclass
class RenderOutput:
    radiance: np.ndarray  # float32 HxWx3 linear
    depth: np.ndarray  # float32 HxW z-depth metres, inf for sky
    labels: np.ndarray  # uint8 HxW


class Renderer:
    """Renders a world through pinhole intrinsics at a pose."""

    def __init__(self, world: World, intrinsics: Intrinsics, rng: np.random.Generator) -> None:
        self.world = world
        self.K = intrinsics
        self.lighting = random_lighting(rng)
        self.textures: dict[str, Texture] = make_textures(rng)
        self.shadow = ShadowMap(world, self.lighting)
        self.raster = Rasterizer(intrinsics.width, intrinsics.height)
        rx, ry = intrinsics.rays()
        self.rays = np.stack([rx, ry, np.ones_like(rx)], axis=-1).astype(np.float32)  # HxWx3
        self.ray_norm = np.linalg.norm(self.rays, axis=-1)
        polys = world.polys
        self.labels = np.array([p.label for p in polys], np.uint8)
        self.normals = np.array([p.normal for p in polys])
        self.normals32 = self.normals.astype(np.float32)
        self.tints = np.array([p.tint for p in polys], np.float32)
        self.axis_u = np.array([p.axis_u for p in polys], np.float32)
        self.axis_v = np.array([p.axis_v for p in polys], np.float32)
        self.materials = sorted({p.material for p in polys})
        mat_index = {m: i for i, m in enumerate(self.materials)}
        self.mat = np.array([mat_index[p.material] for p in polys], np.int32)
        self.plane_d = np.array([p.normal @ p.verts[0] for p in polys])
        # fixed per-polygon brightness variation (weathering)
        self.poly_gain = rng.uniform(0.9, 1.1, len(polys)).astype(np.float32)

    def visible(self, pose: np.ndarray) -> np.ndarray:
        R, p = pose[:3, :3], pose[:3, 3]
        c = (self.world.centers - p) @ R  # camera-frame centres
        r = self.world.radii
        K = self.K
        th, tv = (K.width / 2) / K.fx, (K.height / 2) / K.fy
        far = np.where(r > 3.0, FAR_LARGE_M, FAR_SMALL_M)
        dist = np.linalg.norm(c, axis=1) - r
        return np.nonzero(
            (dist < far)
            & (c[:, 2] > -r)
            & (np.abs(c[:, 0]) <= (np.maximum(c[:, 2], 0) + r) * th + r * 1.5)
            & (np.abs(c[:, 1]) <= (np.maximum(c[:, 2], 0) + r) * tv + r * 1.5)
        )[0]

    def geometry(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Depth (inf = sky) and polygon-id buffers at `pose` (4x4 world from camera)."""
        R, p = pose[:3, :3], pose[:3, 3]
        K = self.K
        world = self.world
        self.raster.clear()
        vis = self.visible(pose)
        # back-face culling of closed solids
        to_cam = p - world.verts_pad[vis, 0]
        front = ~world.solid[vis] | (np.einsum("ij,ij->i", self.normals[vis], to_cam) > 1e-9)
        vis = vis[front]
        Vc = (world.verts_pad[vis] - p) @ R  # M x 8 x 3, padding repeats the last vertex
        z = Vc[..., 2]
        zmin, zmax = z.min(axis=1), z.max(axis=1)
        keep = zmax > NEAR_M
        vis, Vc, zmin = vis[keep], Vc[keep], zmin[keep]
        n_c = self.normals[vis] @ R
        d_c = np.einsum("ij,ij->i", n_c, Vc[:, 0])
        with np.errstate(divide="ignore", invalid="ignore"):
            zc = np.maximum(Vc[..., 2], NEAR_M)
            U = K.fx * Vc[..., 0] / zc + K.cx
            V = K.fy * Vc[..., 1] / zc + K.cy
        simple = zmin >= NEAR_M
        # screen bounding boxes (exact for polygons wholly in front of the near plane)
        off = simple & (
            (U.max(1) < -0.5)
            | (U.min(1) > K.width - 0.5)
            | (V.max(1) < -0.5)
            | (V.min(1) > K.height - 0.5)
        )
        guard = 4.0 * max(K.width, K.height)
        inside_guard = (np.abs(U - K.width / 2) < guard).all(1) & (
            np.abs(V - K.height / 2) < guard
        ).all(1)
        rx, ry = self.rays[..., 0], self.rays[..., 1]
        depth, pid = self.raster.depth, self.raster.pid
        nverts = world.nverts[vis]
        todo = np.nonzero(~off & (np.abs(d_c) > 1e-9))[0]
        todo = todo[np.argsort(np.maximum(zmin[todo], 0.0), kind="stable")]  # near first
        for j in todo:
            k = int(vis[j])
            if simple[j]:
                pts = np.stack([U[j, : nverts[j]], V[j, : nverts[j]]], axis=1)
            else:
                vc = _clip(Vc[j, : nverts[j]], 2, NEAR_M, True)
                if len(vc) < 3:
                    continue
                pts = np.stack(
                    [K.fx * vc[:, 0] / vc[:, 2] + K.cx, K.fy * vc[:, 1] / vc[:, 2] + K.cy], axis=1
                )
            if not (simple[j] and inside_guard[j]):
                pts = self.raster.guard_clip(pts)
                if len(pts) < 3:
                    continue
            bx0 = max(int(pts[:, 0].min()), 0)
            bx1 = min(math.ceil(pts[:, 0].max()) + 1, K.width)
            by0 = max(int(pts[:, 1].min()), 0)
            by1 = min(math.ceil(pts[:, 1].max()) + 1, K.height)
            if (
                bx0 >= bx1
                or by0 >= by1
                or (zmin[j] > NEAR_M and zmin[j] > depth[by0:by1, bx0:bx1].max())
            ):
                continue  # off screen, or wholly behind what is already drawn
            box = self.raster.cover(pts)
            if box is None:
                continue
            y0, y1, x0, x1, inside = box
            nx, ny, nz = n_c[j]
            den = nx * rx[y0:y1, x0:x1] + ny * ry[y0:y1, x0:x1] + nz
            with np.errstate(divide="ignore", invalid="ignore"):
                zz = (d_c[j] / den).astype(np.float32)
            zb = depth[y0:y1, x0:x1]
            upd = inside & (zz < zb) & (zz > NEAR_M * 0.5)
            zb[upd] = zz[upd]
            pid[y0:y1, x0:x1][upd] = k
        return depth.copy(), pid.copy()

    def render(self, pose: np.ndarray) -> RenderOutput:
        depth, pid = self.geometry(pose)
        R, p = pose[:3, :3], pose[:3, 3]
        L = self.lighting
        H, W = depth.shape
        dirs = self.rays @ R.T.astype(np.float32)  # world directions with camera z = 1
        sky = pid < 0
        hit = ~sky
        out = np.empty((H, W, 3), np.float32)
        dn = dirs / self.ray_norm[..., None]
        if sky.any():  # gradient by elevation, sun disc and glow
            ds = dn[sky]
            elev = np.clip(ds[:, 2], 0.0, 1.0)[:, None]
            sky_col = L.sky_horizon + (L.sky_zenith - L.sky_horizon) * np.sqrt(elev)
            if not L.overcast:
                cos_sun = np.clip(ds @ L.sun, -1, 1)[:, None]
                sky_col = (
                    sky_col + 0.35 * np.power(np.clip(cos_sun, 0, 1), 64) + 8.0 * (cos_sun > 0.9996)
                )
            out[sky] = sky_col * 1.2
        labels = np.full((H, W), SKY, np.uint8)
        hit_idx = np.flatnonzero(hit)
        if hit_idx.size:
            ids = pid.ravel()[hit_idx]
            z = depth.ravel()[hit_idx]
            rn = self.ray_norm.ravel()[hit_idx]
            d_hit = np.take(dirs.reshape(-1, 3), hit_idx, axis=0)
            P = p.astype(np.float32) + z[:, None] * d_hit
            labels.ravel()[hit_idx] = self.labels[ids]
            n = np.take(self.normals32, ids, axis=0)
            cos_v = (n * d_hit).sum(axis=1)
            n[cos_v > 0] *= -1
            footprint = z * rn / self.K.fx / np.maximum(np.abs(cos_v) / rn, 0.15)
            u = (P * np.take(self.axis_u, ids, axis=0)).sum(axis=1)
            v = (P * np.take(self.axis_v, ids, axis=0)).sum(axis=1)
            albedo = np.empty((ids.size, 3), np.float32)
            mats = self.mat[ids]
            order = np.argsort(mats, kind="stable")
            bounds = np.concatenate(
                [[0], np.cumsum(np.bincount(mats, minlength=len(self.materials)))]
            )
            for m in np.nonzero(np.diff(bounds))[0]:
                sel = order[bounds[m] : bounds[m + 1]]
                name = self.materials[m]
                texel = sample(self.textures[name], u[sel], v[sel], footprint[sel])
                tint = self.tints[ids[sel]]
                w = texel[:, 3:4]
                col = texel[:, :3] * (w * tint + (1 - w))
                if name in ("road_main", "zebra"):
                    col = self._paint(name, col, P[sel], u[sel])
                albedo[sel] = col
            albedo *= self.poly_gain[ids][:, None]
            self.shadow.ensure(p)
            lit = self.shadow.lit(P, n)
            sun = np.clip(n @ L.sun.astype(np.float32), 0, None) * lit
            amb = L.ambient * (0.55 + 0.45 * np.clip(n[:, 2], -0.5, 1)) * (1.0 - 0.25 * (1 - lit))
            rad = albedo * (L.sun_intensity * sun + amb)[:, None]
            haze = (1 - np.exp(-(z * rn) / 350.0))[:, None].astype(np.float32)
            out.reshape(-1, 3)[hit_idx] = rad * (1 - haze) + haze * (L.sky_horizon * 1.2).astype(
                np.float32
            )
        return RenderOutput(out, depth, labels)

    def _paint(self, name: str, col: np.ndarray, P: np.ndarray, u: np.ndarray) -> np.ndarray:
        """White road paint: zebra bars across the walking direction, lane lines on the main road."""
        if name == "zebra":
            paint = np.mod(u, 1.0) < 0.5
        else:
            x, y = P[:, 0], P[:, 1]
            half = self.world.params.road_w / 2.0
            centre = (np.abs(x) < 0.06) & (np.mod(y, 8.0) < 3.0)
            edge = np.abs(np.abs(x) - (half - 0.3)) < 0.05
            crossing = np.zeros_like(centre)
            for y0, y1 in self.world.intersections:
                crossing |= (y > y0) & (y < y1)
            paint = (centre | edge) & ~crossing
        wear = np.clip(0.75 + 0.1 * np.sin(P[:, 0] * 7.1 + P[:, 1] * 3.3), 0, 1)[:, None]
        return np.where(paint[:, None], wear * np.array([0.8, 0.8, 0.78], np.float32), col).astype(
            np.float32
        )
