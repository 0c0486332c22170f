"""Panoramic camera model: what the robot's omnidirectional camera sees from a pose.

The real camera looks up into a convex mirror and produces a circular 640x480
image whose unwrap is a 1500x240 panorama (paper, section 2). We render the
panorama first, by column-wise ray casting (one ray per column, against every
wall at once), then wrap it into the circular image with ``cv2.remap``:

- panorama column ``j`` looks at bearing ``360 j / 1500`` degrees clockwise from
  the robot's front; row ``i`` at an elevation from ``elev_top_deg`` (row 0) down to
  ``elev_bottom_deg`` (last row);
- in the circular image the robot's front is up, bearings run clockwise, and
  the outer radius is the top row of the panorama.

Two styles. ``photo`` (the default, what the robot's vision is run on): walls,
landmark posts and the floor carry real photographs (:mod:`sim_backend.textures`,
chosen by texture id, mip-mapped by distance), lit by a light from a fixed
world direction with a shade per wall, seen through a slightly blurred lens
(``blur_sigma``) with an exposure gain (``gain``, plus a small per-frame
flicker) and sensor noise (``noise_sd``) on the camera's own pixels. ``flat``:
walls with vertical stripes and posts with grey bands on a plain ceiling and
floor, for the geometry tests (a pixel is a wall, a post or the background).
Noise comes from frames drawn once from the seed, so a (pose, frame number)
renders the same image every time.

Landmark posts are thin cylinders, taller than the walls. An ``occluder`` (an
object close to the robot, e.g. a person) can hide part of the view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from . import textures
from .world import World

TEXELS_PER_M = 400.0  # texture resolution on walls, posts and floor (a 256-texel photo covers 0.64 m)
STRUT_WIDTH_DEG = 2.0  # a mirror support's width in the view (a 5 mm rod 14 cm from the camera's axis)
STRUT_LEVEL = 30.0  # its grey level (dark metal)
LIGHT_FROM = 0.7  # radians (counter-clockwise from east): the direction the room's main light comes from


@dataclass(frozen=True)
class MirrorGeometry:
    width: int = 640
    height: int = 480
    cx: float = 320.0
    cy: float = 240.0
    r_inner: float = 40.0  # the mirror's centre shows the camera itself: no scene inside this radius
    r_outer: float = 236.0
    pano_width: int = 1500
    pano_height: int = 240
    elev_top_deg: float = 25.0
    elev_bottom_deg: float = -35.0

    def elevations(self) -> np.ndarray:
        return np.radians(np.linspace(self.elev_top_deg, self.elev_bottom_deg, self.pano_height))

    def wrap_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """For cv2.remap: each circular-image pixel's (column, row) in the panorama."""
        ys, xs = np.mgrid[0 : self.height, 0 : self.width].astype(np.float32)
        dx, dy = xs - self.cx, ys - self.cy
        r = np.sqrt(dx * dx + dy * dy)
        bearing = np.mod(np.arctan2(dx, -dy), 2 * np.pi)  # clockwise from up
        col = bearing / (2 * np.pi) * self.pano_width
        row = (self.r_outer - r) / (self.r_outer - self.r_inner) * (self.pano_height - 1)
        outside = (r < self.r_inner) | (r > self.r_outer)
        col[outside], row[outside] = -10.0, -10.0
        return col.astype(np.float32), row.astype(np.float32)

    def row_radii(self) -> np.ndarray:
        """(pano_height,) the radius in the circular image of each panorama row (row 0: the outer one)."""
        rows = np.arange(self.pano_height, dtype=np.float32)
        return self.r_outer - rows / (self.pano_height - 1) * (self.r_outer - self.r_inner)

    def unwrap_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """For cv2.remap: each panorama pixel's (x, y) in the circular image."""
        _, cols = np.mgrid[0 : self.pano_height, 0 : self.pano_width].astype(np.float32)
        bearing = cols / self.pano_width * 2 * np.pi
        r = self.row_radii()[:, None]
        return (self.cx + r * np.sin(bearing)).astype(np.float32), (self.cy - r * np.cos(bearing)).astype(np.float32)


class PanoramicCamera:
    def __init__(
        self,
        world: World,
        geometry: MirrorGeometry | None = None,
        *,
        camera_height: float = 0.30,
        post_radius: float = 0.03,
        post_height: float = 0.90,
        noise_sd: float = 2.0,
        seed: int = 0,
        noise_frames: int = 8,
        style: str = "photo",
        gain: float = 1.0,
        blur_sigma: float = 0.7,
        flicker: float = 0.03,
        gain_jitter: float = 0.0,
        post_miss: float = 0.0,
        lamp: tuple[float, float] | None = None,
        struts: tuple[float, ...] = (),
        exposure_s: float = 0.0,
    ) -> None:
        """``gain_jitter``: the exposure of each frame varies by up to this fraction (robustness tests);
        ``post_miss``: each landmark post is missing from a frame with this probability; ``lamp``:
        (direction, amplitude), photo style: light from one side of the room (a lamp, a window) on top of its own:
        everything seen towards ``direction`` (radians, counter-clockwise from east) is brighter by
        ``amplitude``, the other way darker, smoothly in between. ``struts``: the mirror's supports, dark bars
        ``STRUT_WIDTH_DEG`` wide across the whole view at these bearings (degrees clockwise from the robot's front):
        what a real omnidirectional camera sees of itself, the same in every frame. ``exposure_s``: how long the
        sensor integrates a frame; a frame taken while the robot turns (``render(..., turn_rate=)``) is smeared
        along the panorama by the angle turned meanwhile (0: every frame as sharp as a still one)."""
        if not (math.isfinite(exposure_s) and 0.0 <= exposure_s <= 0.5):
            raise ValueError(f"camera exposure_s={exposure_s!r} is not a time in seconds in [0, 0.5]")
        self.exposure_s = float(exposure_s)
        if style not in ("photo", "flat"):
            raise ValueError(f"camera style {style!r} is not 'photo' or 'flat'")
        self.style, self.gain, self.blur_sigma, self.flicker = style, gain, blur_sigma, flicker
        self.world = world
        self.geom = g = geometry or MirrorGeometry()
        self.hc, self.post_radius, self.post_height = camera_height, post_radius, post_height
        self._tan_e = np.tan(g.elevations()).astype(np.float32)
        self._rows = np.arange(g.pano_height, dtype=np.float32)
        self._bearings = 2 * np.pi * np.arange(g.pano_width) / g.pano_width
        e_top, e_bot = math.radians(g.elev_top_deg), math.radians(g.elev_bottom_deg)
        self._e_top, self._e_bot = e_top, e_bot
        # background: a bright ceiling above the horizon, a dark floor below
        self._background = np.where(self._tan_e > 0, 205, 45).astype(np.uint8)
        tex = world.segment_texture
        self._wall_period = (0.08 + 0.04 * (tex % 7)).astype(np.float32)
        self._wall_level = (70 + 25 * (tex % 4)).astype(np.float32)
        # post band patterns: fixed per texture id (not per seed), so a landmark always looks the same
        self._band_h = 0.1
        n_bands = int(math.ceil(post_height / self._band_h))
        patterns = np.random.default_rng(20060101).integers(0, 256, size=(256, n_bands))
        self._post_pattern = patterns.astype(np.uint8)
        rng = np.random.default_rng(seed)
        shape = (g.pano_height, g.pano_width) if style == "flat" else (g.height, g.width)
        self._noise = (
            rng.normal(0.0, noise_sd, size=(noise_frames, *shape)).astype(np.int16) if noise_sd > 0 else None
        )
        self._flicker = 1.0 + flicker * rng.uniform(-1.0, 1.0, max(1, noise_frames))
        self._jitter = 1.0 + gain_jitter * rng.uniform(-1.0, 1.0, 101)  # 101 frames before it repeats
        self.post_miss, self.seed = post_miss, seed
        if lamp is not None and not (len(lamp) == 2 and math.isfinite(lamp[0]) and 0.0 <= lamp[1] < 1.0):
            raise ValueError(f"camera lamp {lamp!r} is not (a finite direction in radians, amplitude in [0, 1))")
        self.lamp = lamp
        if not all(math.isfinite(b) for b in struts):
            raise ValueError(f"camera struts {struts!r}: bearings in degrees expected")
        self._strut_cover = self._struts_cover(tuple(float(b) for b in struts)) if struts else None
        mx, my = g.wrap_maps()
        self._wrap = (mx, my)
        n_photos = len(textures.PHOTOS)
        # photo style: which photograph each wall and post shows, and where in it; a shade per wall
        self._wall_photo = (tex % n_photos).astype(np.intp)
        self._wall_u0 = (97.0 * np.arange(len(tex))).astype(np.float32)
        self._wall_shade = (0.8 + 0.35 * np.mod(np.arange(len(tex)) * 0.618034, 1.0)).astype(np.float32)
        self._post_photo = (np.asarray(world.landmark_texture, np.intp) * 5 + 3) % n_photos
        self._floor_photo = 1  # gravel
        self._pixel_angle = 2 * math.pi / g.pano_width  # radians a pixel spans (columns; rows are similar)

    def _struts_cover(self, struts: tuple[float, ...]) -> np.ndarray:
        """(pano_width,) the share of each column's pixel the supports cover (anti-aliased edges)."""
        gw = self.geom.pano_width
        cols = np.arange(gw)
        half = STRUT_WIDTH_DEG / 360.0 * gw / 2
        cover = np.zeros(gw, np.float32)
        for b in struts:
            off = np.abs(_signed_columns(cols, b / 360.0 * gw, gw))
            cover = np.maximum(cover, np.clip(half + 0.5 - off, 0.0, 1.0))
        return cover

    def _draw_struts(self, pano: np.ndarray) -> np.ndarray:
        if self._strut_cover is None:
            return pano
        c = self._strut_cover[None, :]
        return (pano * (1.0 - c) + STRUT_LEVEL * c).astype(pano.dtype)

    def _row_of(self, e):
        """Panorama row (fractional) seen at elevation ``e`` (radians)."""
        return (self._e_top - e) / (self._e_top - self._e_bot) * (self.geom.pano_height - 1)

    def panorama(self, x: float, y: float, theta: float, frame: int = 0, occluder=None) -> np.ndarray:
        """The (pano_height, pano_width) grey panorama seen from pose (x, y, theta), with the sensor's
        noise (photo style: the scene as the lens sees it, exposure and noise applied, no blur)."""
        if self.style == "flat":
            return self._flat_panorama(x, y, theta, frame)
        scene = self.scene(x, y, theta, occluder, frame)
        return self._expose(scene, frame, self._pano_noise(frame))

    def _pano_noise(self, frame: int) -> np.ndarray | None:
        if self._noise is None:
            return None
        g = self.geom
        n = self._noise[frame % len(self._noise)]
        return np.resize(n, (g.pano_height, g.pano_width))

    def _expose(self, img: np.ndarray, frame: int, noise: np.ndarray | None) -> np.ndarray:
        k = self.gain * float(self._flicker[frame % len(self._flicker)] * self._jitter[frame % len(self._jitter)])
        out = img.astype(np.float32) * k
        if noise is not None:
            out += noise
        return np.clip(out, 0, 255).astype(np.uint8)

    def _floor_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rows below the horizon (the last rows of the panorama), the ground distance each sees and
        the floor photo's mip level there (both fixed for the camera)."""
        if not hasattr(self, "_floor"):
            fr = np.nonzero(self._tan_e < 0)[0]
            assert np.array_equal(fr, np.arange(fr[0], self.geom.pano_height)), "elevations fall row by row"
            r = (-self.hc / self._tan_e[fr]).astype(np.float32)
            self._floor = fr, r, textures.level_for(r * self._pixel_angle * TEXELS_PER_M * (1.0 + r / self.hc))
        return self._floor

    def scene(self, x: float, y: float, theta: float, occluder=None, frame: int = 0,
              turn_rate: float = 0.0) -> np.ndarray:
        """Photo style: the lit, textured panorama before the lens and the sensor (float32, 0..255); with an
        exposure time, what the world shows is smeared by ``turn_rate`` (``motion_blur``), the person beside the
        robot too (it stands at a world azimuth: a turn moves it across the view), but not what turns with the
        robot (the mirror's supports).

        Computed on whole (row, column) grids rather than on the gathered wall and floor pixels: a wall
        pixel's height and a floor pixel's ground distance are products of a row's elevation and a
        column's distance, and selecting afterwards gives the same values elementwise at half the cost of
        gathering and scattering indices."""
        w, g = self.world, self.geom
        angles = theta - self._bearings  # world direction of each column (counter-clockwise from east)
        dist, seg, u = w.ray_cast(np.array([[x, y]]), angles[None, :])
        dist, seg, u = dist[0], seg[0], u[0]
        hit = seg >= 0
        sg = np.where(hit, seg, 0)
        d = np.where(np.isfinite(dist), dist, 1e3).astype(np.float32)
        light = (1.0 + 0.15 * np.cos(angles - LIGHT_FROM)).astype(np.float32)
        rows = self._rows[:, None]
        top = self._row_of(np.arctan2(w.wall_height - self.hc, d))
        bottom = self._row_of(np.arctan2(-self.hc, d))
        # ceiling: bright, brighter towards the light
        pano = np.broadcast_to((205.0 * (0.92 + 0.08 * light))[None, :], (g.pano_height, g.pano_width)).copy()
        # floor (below the horizon and below the wall's foot): the photo laid on the ground plane
        fr, r_row, lev = self._floor_rows()
        below = rows[fr] + 0.5 > bottom[None, :]  # (and under the wall's partly covered foot)
        cos_a, sin_a = np.cos(angles).astype(np.float32), np.sin(angles).astype(np.float32)
        r = r_row[:, None]
        floor = textures.sample(self._floor_photo, lev[:, None], _times(x + r * cos_a[None, :], TEXELS_PER_M),
                                _times(y + r * sin_a[None, :], TEXELS_PER_M))
        sub = pano[fr[0]:]  # the floor rows are the last ones (a view into pano)
        np.copyto(sub, cv2.LUT(floor, _FLOOR_LEVEL), where=below)  # a dark, low-contrast floor (lino, not gravel)
        # walls: only their pixels are textured; a pixel the wall's top or foot crosses is covered in part
        # (anti-aliased: a real pixel integrates the light over its area, so a sub-pixel move of an edge
        # changes it by a fraction instead of switching it)
        cover = np.minimum(rows + 0.5, bottom[None, :])
        cover -= np.maximum(rows - 0.5, top[None, :])
        wall = cover > 0  # (the pixel's top below the wall's top, its foot above the wall's foot)
        wall &= hit[None, :]
        np.clip(cover, 0.0, 1.0, out=cover)
        z = _plus(d[None, :] * self._tan_e[:, None], self.hc)  # height on the wall seen by each pixel
        along = u * w.segment_length[sg]
        lev_w = textures.level_for(d * self._pixel_angle * TEXELS_PER_M)
        v = _times(np.subtract(w.wall_height, z, out=z), TEXELS_PER_M)  # down the wall's photograph
        tex = textures.sample(self._wall_photo[sg][None, :], lev_w[None, :],
                              (along * TEXELS_PER_M + self._wall_u0[sg])[None, :], v)
        lit = tex * (light * self._wall_shade[sg])[None, :]
        lit -= pano
        lit *= cover
        lit += pano
        np.copyto(pano, lit, where=wall)
        self._draw_posts(pano, x, y, theta, d, light, frame)
        if self.lamp is not None:
            pano *= (1.0 + self.lamp[1] * np.cos(angles - self.lamp[0])).astype(np.float32)[None, :]
        if occluder is not None:
            self._occlude(pano, theta, *occluder)
        if self.exposure_s > 0 and turn_rate:
            pano = self.motion_blur(pano, turn_rate)
        return self._draw_struts(pano)

    def _occlude(self, pano: np.ndarray, theta: float, azimuth: float, half_width: float) -> None:
        """An object 0.4 m from the robot, in world direction ``azimuth`` (counter-clockwise from east),
        ``half_width`` radians either side, from the floor to 1.7 m (a person beside the robot)."""
        g = self.geom
        centre = math.fmod(theta - azimuth, 2 * math.pi) % (2 * math.pi) / (2 * math.pi) * g.pano_width
        cols = np.arange(g.pano_width)
        off = _signed_columns(cols, centre, g.pano_width)
        c = np.nonzero(np.abs(off) <= half_width / (2 * math.pi) * g.pano_width)[0]
        z = self.hc + 0.4 * self._tan_e  # heights seen at 0.4 m
        r = np.nonzero((z >= 0) & (z <= 1.7))[0]
        lev = textures.level_for(np.array(0.4 * self._pixel_angle * TEXELS_PER_M))
        # the texture is the person's: across it by the angle from its centre, so the robot turning in place
        # sees the same person turned (indexed by the panorama's column, it slid across the silhouette as the
        # robot turned: a new pattern at every heading, which no person shows)
        person = textures.sample(9, lev, (off[c] * 0.4 * self._pixel_angle * TEXELS_PER_M)[None, :],
                                 ((1.7 - z[r]) * TEXELS_PER_M)[:, None])
        pano[np.ix_(r, c)] = 0.8 * person

    def _flat_panorama(self, x: float, y: float, theta: float, frame: int = 0) -> np.ndarray:
        w = self.world
        angles = theta - self._bearings  # column j looks clockwise from the front
        dist, seg, u = w.ray_cast(np.array([[x, y]]), angles[None, :])
        dist, seg, u = dist[0], seg[0], u[0]
        d = np.where(np.isfinite(dist), dist, 1e3).astype(np.float32)
        top = self._row_of(np.arctan2(w.wall_height - self.hc, d))
        bottom = self._row_of(np.arctan2(-self.hc, d))
        along = u * w.segment_length[seg]
        stripes = (np.floor(along / self._wall_period[seg]) % 2).astype(np.float32)
        value = (self._wall_level[seg] + 60.0 * stripes).astype(np.uint8)
        rows = self._rows[:, None]
        wall = (rows >= top[None, :]) & (rows <= bottom[None, :]) & (seg >= 0)[None, :]
        pano = np.where(wall, value[None, :], self._background[:, None])
        self._draw_posts(pano, x, y, theta, d, None, frame)
        pano = self._draw_struts(pano)
        if self._noise is not None:
            noisy = pano.astype(np.int16) + self._noise[frame % len(self._noise)]
            pano = np.clip(noisy, 0, 255).astype(np.uint8)
        return pano

    def _draw_posts(self, pano: np.ndarray, x: float, y: float, theta: float, wall_d: np.ndarray,
                    light: np.ndarray | None, frame: int = 0) -> None:
        w, gw = self.world, self.geom.pano_width
        if not len(w.landmarks):
            return
        visible, bearing, dist = w.landmark_view(np.array([[x, y]]))
        visible, bearing, dist = visible[0], bearing[0], dist[0]
        shown_posts = visible & (dist > self.post_radius)
        if self.post_miss > 0:
            shown_posts &= np.random.default_rng((self.seed, frame)).random(len(shown_posts)) >= self.post_miss
        idx = np.nonzero(shown_posts)[0]
        if not len(idx):
            return
        centre = np.mod(theta - bearing[idx], 2 * np.pi) / (2 * np.pi) * gw  # (L,)
        half = np.arcsin(np.minimum(1.0, self.post_radius / dist[idx])) / (2 * np.pi) * gw
        # Only the columns near each post can show it: (post, column) pairs over each post's window, the
        # column's distance from the post's centre and the share of its pixel the post covers, as on the whole
        # (posts x columns) grid but without it (a post spans a few columns of 1,500; half a post's width is
        # under a quarter turn, as it is further than its radius, so a window never wraps onto itself)
        reach = np.ceil(np.maximum(half, 0.5) + 2.0).astype(np.int64)  # (a column to spare)
        width = 2 * reach + 1
        post = np.repeat(np.arange(len(idx)), width)
        step = np.arange(len(post)) - np.repeat(np.cumsum(width) - width, width)
        col = np.mod(np.floor(centre).astype(np.int64)[post] - reach[post] + step, gw)
        off = np.abs(_signed_columns(col, centre[post], gw))
        if light is None:  # flat style: a post covers whole columns (the geometry tests count its pixels)
            overlap = (off <= np.maximum(half[post], 0.5)).astype(np.float32)
        else:  # photo: the fraction of each column's pixel the post covers (anti-aliased, as the walls)
            overlap = np.maximum(0.0, np.minimum(off + 0.5, half[post]) - np.maximum(off - 0.5, -half[post]))
        covers = np.nonzero(overlap > 0)[0]
        # each column shows the nearest post covering it (the first of equals, as an argmin over the posts would)
        order = covers[np.lexsort((post[covers], dist[idx][post[covers]], col[covers]))]
        cols_hit, first = np.unique(col[order], return_index=True)
        pick = order[first]  # the (post, column) pair each covered column shows
        near_d = dist[idx][post[pick]]
        front = near_d < wall_d[cols_hit]
        shown, pick = cols_hit[front], pick[front]
        if not len(shown):
            return
        nearest_post = post[pick]
        pd = near_d[front].astype(np.float32)
        z = self.hc + pd[None, :] * self._tan_e[:, None]  # height seen by each row, (H, n)
        inside = (z >= 0) & (z <= self.post_height)
        lm = idx[nearest_post]
        if light is not None:  # photo: the post's top and foot cover their pixels in part too
            top = self._row_of(np.arctan2(self.post_height - self.hc, pd))[None, :]
            foot = self._row_of(np.arctan2(-self.hc, pd))[None, :]
            rr = self._rows[:, None]
            cover = np.clip(np.minimum(rr + 0.5, foot) - np.maximum(rr - 0.5, top), 0.0, 1.0)
            cover *= overlap[pick][None, :]
            inside = cover > 0
        if light is None:  # flat style: grey bands
            band = np.clip((z / self._band_h).astype(np.int32), 0, self._post_pattern.shape[1] - 1)
            tex = w.landmark_texture[lm] % len(self._post_pattern)
            values = self._post_pattern[tex[None, :], band]
        else:  # photo style: a photograph wrapped round the post
            k = nearest_post
            signed = _signed_columns(shown, centre[k], gw)
            across = np.clip(signed / np.maximum(half[k], 0.5), -1.0, 1.0)
            uu = (np.arcsin(across) + math.pi / 2) * self.post_radius * TEXELS_PER_M + 61.0 * lm
            lev = textures.level_for(pd * self._pixel_angle * TEXELS_PER_M)[None, :]
            values = textures.sample(self._post_photo[lm][None, :], lev, uu[None, :],
                                     (self.post_height - z) * TEXELS_PER_M) * light[shown][None, :]
        if light is None:
            pano[:, shown] = np.where(inside, values, pano[:, shown])
        else:
            pano[:, shown] += cover * (values - pano[:, shown])

    def wrap(self, pano: np.ndarray) -> np.ndarray:
        """Panorama -> circular camera image (grey)."""
        padded = np.concatenate([pano, pano[:, :1]], axis=1)  # column W is column 0 again
        return cv2.remap(padded, self._wrap[0], self._wrap[1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def footprint(self, scene: np.ndarray) -> np.ndarray:
        """The scene as the circular image's pixels integrate it: each panorama row blurred along the row
        by the width of a camera pixel there. Towards the mirror's centre a camera pixel spans up to six
        panorama columns (1500 columns on a circle of 2 pi r_inner = 251 pixels); sampled without this, the
        circle aliased, and what it showed changed with every fraction of a column the robot turned.
        A box of w columns has the variance w^2 / 12 (a panorama column already one column's), so the
        Gaussian's sigma is sqrt((w^2 - 1) / 12); rows share a blur in bands a quarter-column of sigma
        wide (one horizontal blur per band, the panorama wrapped round)."""
        if not hasattr(self, "_bands"):
            g = self.geom
            w = g.pano_width / (2 * np.pi * np.maximum(g.row_radii(), 1.0))
            q = np.round(np.sqrt(np.maximum(w * w - 1.0, 0.0) / 12.0) * 4.0) / 4.0
            self._bands = [(float(v), np.nonzero(q == v)[0]) for v in np.unique(q) if v > 0]
        out = scene.copy()
        for sigma, rows in self._bands:  # (the blur is along rows only: a band's rows need not be adjacent)
            pad = int(math.ceil(3 * sigma))
            band = cv2.copyMakeBorder(np.ascontiguousarray(scene[rows]), 0, 0, pad, pad, cv2.BORDER_WRAP)
            out[rows] = cv2.GaussianBlur(band, (2 * pad + 1, 1), sigma, borderType=cv2.BORDER_REPLICATE)[:, pad:-pad]
        return out

    def motion_blur(self, scene: np.ndarray, turn_rate: float) -> np.ndarray:
        """The scene as the sensor integrates it over ``exposure_s`` while the robot turns at ``turn_rate``
        (rad/s). A turn moves the whole panorama along its columns (the few mm a robot drives in a frame's time
        move nothing measurable), so the frame is the mean of the panorama shifted by every angle passed during
        the exposure, centred on the frame's own heading: a box ``|turn_rate| * exposure_s`` columns wide along
        each row, each column weighted by how much of it the box covers, the panorama wrapped round. (Measured
        against the mean of 64 scenes rendered at the headings passed: mean absolute difference 0.35 / 0.25
        grey levels for a turn of 3 / 8 columns, against 2.4 / 5.1 for the sharp scene; weighting the columns by
        linear interpolation of each shift instead blurred turns of under a column twice as wrongly.)"""
        width = abs(turn_rate) * self.exposure_s / (2 * math.pi) * self.geom.pano_width
        if width <= 1.0:  # a box within one column: the column's own light (see above)
            return scene
        n = int(math.ceil(width / 2 + 0.5))
        j = np.arange(-n, n + 1)
        cover = np.minimum(j + 0.5, width / 2) - np.maximum(j - 0.5, -width / 2)
        taps = (np.maximum(cover, 0.0) / width).astype(np.float32)
        padded = cv2.copyMakeBorder(scene, 0, 0, n, n, cv2.BORDER_WRAP)
        out = cv2.filter2D(padded, -1, taps[None, :], borderType=cv2.BORDER_REPLICATE)
        return np.ascontiguousarray(out[:, n:-n])

    def render(self, x: float, y: float, theta: float, frame: int = 0, occluder=None,
               turn_rate: float = 0.0) -> np.ndarray:
        """The circular 640x480 BGR image the camera delivers; ``turn_rate`` (rad/s) blurs what the world
        shows along the panorama for the time of the exposure (``exposure_s``; none by default; photo style)."""
        if self.style == "flat":
            return cv2.cvtColor(self.wrap(self.panorama(x, y, theta, frame)), cv2.COLOR_GRAY2BGR)
        scene = self.footprint(self.scene(x, y, theta, occluder, frame, turn_rate))
        img = self.wrap(np.clip(scene, 0, 255).astype(np.uint8))
        if self.blur_sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur_sigma)
        noise = None if self._noise is None else self._noise[frame % len(self._noise)]
        return cv2.cvtColor(self._expose(img, frame, noise), cv2.COLOR_GRAY2BGR)


# the floor's grey level for each texel value of its photograph: 75 + 0.3 (texel - 128), a dark, low-contrast floor
_FLOOR_LEVEL = (75.0 + 0.3 * (np.arange(256) - 128.0)).astype(np.float32)


def _plus(a: np.ndarray, b) -> np.ndarray:
    """``a + b`` into ``a`` (a new array the caller owns): whole-panorama maps without a temporary each."""
    a += b
    return a


def _times(a: np.ndarray, b) -> np.ndarray:
    """``a * b`` into ``a`` (as :func:`_plus`)."""
    a *= b
    return a


def _signed_columns(cols, centre, width: int):
    """How far each column is from ``centre`` round the panorama, signed, in [-width / 2, width / 2)."""
    return np.mod(cols - centre + width / 2, width) - width / 2


def unwrap(image: np.ndarray, geometry: MirrorGeometry | None = None) -> np.ndarray:
    """Circular image -> panorama (the perception stage has its own, from the same geometry)."""
    g = geometry or MirrorGeometry()
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    mx, my = g.unwrap_maps()
    return cv2.remap(gray, mx, my, cv2.INTER_LINEAR)
