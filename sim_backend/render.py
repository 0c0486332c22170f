"""Draw a world (and optionally a trajectory) to PNG — the background of the paper's Fig. 3 and Fig. 5.

    python -m sim_backend.render WORLD --out world.png [--trajectory traj.npy|.csv]
                                 [--panorama pano.png --pose X,Y,THETA]

Walls and obstacles in black, landmarks as blue crosses, sources as coloured
discs (eat green, drink blue, rest orange), the start pose as a red arrow.
Drawing is OpenCV's; y points up in the figure, as in the world.
"""

from __future__ import annotations

import argparse
import math
import sys

import cv2
import numpy as np

from .world import World, WorldError

SOURCE_COLOURS = {"eat": (60, 170, 60), "drink": (200, 120, 30), "rest": (40, 140, 240)}  # BGR


class Canvas:
    def __init__(self, world: World, px_per_m: float = 100.0, margin: int = 20) -> None:
        self.world, self.k, self.margin = world, px_per_m, margin
        w, h = world.size
        self.width = int(round(w * px_per_m)) + 2 * margin
        self.height = int(round(h * px_per_m)) + 2 * margin
        self.image = np.full((self.height, self.width, 3), 255, np.uint8)

    def px(self, xy) -> np.ndarray:
        """World metres (..., 2) to integer pixel coordinates (y flipped)."""
        xy = np.asarray(xy, dtype=float)
        u = self.margin + xy[..., 0] * self.k
        v = self.height - self.margin - xy[..., 1] * self.k
        return np.stack([u, v], axis=-1).round().astype(np.int32)

    def draw_world(self) -> Canvas:
        img, w = self.image, self.world
        for x0, y0, x1, y1 in w.obstacles:
            cv2.rectangle(img, tuple(self.px([x0, y1])), tuple(self.px([x1, y0])), (150, 150, 150), -1)
        for s in w.sources:
            c = tuple(int(v) for v in self.px([s.x, s.y]))
            cv2.circle(img, c, int(s.radius * self.k), SOURCE_COLOURS[s.kind], -1, cv2.LINE_AA)
            cv2.putText(img, s.kind, (c[0] - 14, c[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1,
                        cv2.LINE_AA)
        ends = self.px(w.segments.reshape(-1, 2, 2))
        cv2.polylines(img, list(ends.reshape(-1, 2, 1, 2)), False, (0, 0, 0), 3, cv2.LINE_AA)
        for c in self.px(w.landmark_xy):
            cv2.drawMarker(img, tuple(int(v) for v in c), (200, 40, 0), cv2.MARKER_CROSS, 9, 2)
        x, y, th = w.start
        a, b = self.px([x, y]), self.px([x + 0.25 * math.cos(th), y + 0.25 * math.sin(th)])
        cv2.arrowedLine(img, tuple(int(v) for v in a), tuple(int(v) for v in b), (0, 0, 220), 2, cv2.LINE_AA)
        return self

    def draw_trajectory(self, xy: np.ndarray, colour=(0, 0, 220), thickness: int = 1) -> Canvas:
        pts = self.px(np.asarray(xy, dtype=float)[:, :2]).reshape(-1, 1, 2)
        cv2.polylines(self.image, [pts], False, colour, thickness, cv2.LINE_AA)
        return self

    def draw_scale_bar(self, metres: float = 1.0) -> Canvas:
        """A bar of ``metres`` under the world's bottom-left corner, labelled."""
        y = self.height - max(4, self.margin // 3)
        x0, x1 = self.margin, self.margin + int(round(metres * self.k))
        cv2.line(self.image, (x0, y), (x1, y), (0, 0, 0), 2)
        cv2.putText(self.image, f"{metres:g} m", (x1 + 6, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1,
                    cv2.LINE_AA)
        return self

    def save(self, path: str) -> None:
        if not cv2.imwrite(path, self.image):
            raise OSError(f"could not write {path!r} (is the suffix .png?)")


def load_trajectory(path: str) -> np.ndarray:
    data = np.load(path) if path.endswith(".npy") else np.loadtxt(path, delimiter=",", ndmin=2)
    if data.ndim != 2 or data.shape[1] < 2:
        raise ValueError(f"trajectory {path!r} must be rows of x, y[, theta]; got shape {data.shape}")
    return data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_backend.render", description=__doc__.splitlines()[0])
    ap.add_argument("world", help="preset name (one-room, two-rooms, four-rooms) or a .toml/.json file")
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--trajectory", help=".npy or .csv of x, y[, theta] rows to draw")
    ap.add_argument("--px-per-m", type=float, default=100.0)
    ap.add_argument("--panorama", help="also write the camera's view (circular image) to this PNG")
    ap.add_argument("--pose", default=None, help="X,Y,THETA of the --panorama view (default: the start)")
    a = ap.parse_args(argv)
    try:
        world = World.load(a.world)
        canvas = Canvas(world, a.px_per_m).draw_world()
        if a.trajectory:
            canvas.draw_trajectory(load_trajectory(a.trajectory))
        canvas.save(a.out)
        if a.panorama:
            from .camera import PanoramicCamera

            pose = world.start if a.pose is None else tuple(float(v) for v in a.pose.split(","))
            if len(pose) != 3:
                raise ValueError(f"--pose {a.pose!r} must be X,Y,THETA")
            cam = PanoramicCamera(world)
            if not cv2.imwrite(a.panorama, cam.render(*pose)):
                raise OSError(f"could not write {a.panorama!r}")
    except (WorldError, ValueError, OSError) as e:
        print(f"render: {e}", file=sys.stderr)
        return 2
    print(f"wrote {a.out}" + (f" and {a.panorama}" if a.panorama else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
