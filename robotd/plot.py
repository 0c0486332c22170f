"""A small line plot drawn with OpenCV, for the experiments' figures (title, caption, axes with ticks,
lines, markers, a shaded band, a legend). OpenCV is already a dependency; a plotting library is not."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

BLACK, GREY = (0, 0, 0), (170, 170, 170)
_FONT = cv2.FONT_HERSHEY_SIMPLEX


class Plot:
    def __init__(self, xlim: tuple[float, float], ylim: tuple[float, float], title: str, caption: str,
                 xlabel: str, ylabel: str, size: tuple[int, int] = (760, 500)) -> None:
        self.w, self.h = size
        self.left, self.top, self.right, self.bottom = 70, 72, 20, 70
        self.xlim, self.ylim = xlim, ylim
        self.img = np.full((self.h, self.w, 3), 255, np.uint8)
        self._legend: list[tuple[str, tuple[int, int, int]]] = []
        self._text(title, (self.left, 20), 0.5, BLACK)
        self._text(caption, (self.left, 38), 0.42, (60, 60, 60))
        self._text(ylabel, (4, self.top - 14), 0.45, BLACK)
        pw = self.w - self.left - self.right
        self._text(xlabel, (self.left + pw // 2 - 4 * len(xlabel), self.h - 22), 0.45, BLACK)
        cv2.rectangle(self.img, self.px(xlim[0], ylim[1]), self.px(xlim[1], ylim[0]), GREY, 1)

    def _text(self, text: str, at: tuple[int, int], scale: float, colour) -> None:
        cv2.putText(self.img, text, at, _FONT, scale, colour, 1, cv2.LINE_AA)

    def px(self, x: float, y: float) -> tuple[int, int]:
        (x0, x1), (y0, y1) = self.xlim, self.ylim
        pw, ph = self.w - self.left - self.right, self.h - self.top - self.bottom
        return int(round(self.left + (x - x0) / (x1 - x0) * pw)), int(round(self.top + (y1 - y) / (y1 - y0) * ph))

    def ticks(self, xs: Sequence[float], ys: Sequence[float], fmt: str = "g") -> Plot:
        for x in xs:
            px, py = self.px(x, self.ylim[0])
            cv2.line(self.img, (px, py), (px, py + 5), BLACK, 1)
            self._text(format(x, fmt), (px - 8, py + 18), 0.4, BLACK)
        for y in ys:
            px, py = self.px(self.xlim[0], y)
            cv2.line(self.img, (px - 5, py), (px, py), BLACK, 1)
            self._text(format(y, fmt), (8, py + 4), 0.4, BLACK)
        return self

    def line(self, xs, ys, colour, label: str | None = None, thickness: int = 1, marker: int = 0,
             filled: bool = True) -> Plot:
        pts = [self.px(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]
        if len(pts) > 1:
            cv2.polylines(self.img, [np.array(pts, np.int32).reshape(-1, 1, 2)], False, colour, thickness,
                          cv2.LINE_AA)
        for p in pts if marker else ():
            cv2.circle(self.img, p, marker, colour, -1 if filled else 1, cv2.LINE_AA)
        if label:
            self._legend.append((label, colour))
        return self

    def points(self, xs, ys, colour, label: str | None = None, marker: int = 4, filled: bool = True) -> Plot:
        """Markers alone (a scatter), no line between them."""
        for x, y in zip(xs, ys, strict=True):
            cv2.circle(self.img, self.px(float(x), float(y)), marker, colour, -1 if filled else 1, cv2.LINE_AA)
        if label:
            self._legend.append((label, colour))
        return self

    def band(self, xs, lo, hi, colour, label: str | None = None) -> Plot:
        """A shaded region between ``lo`` and ``hi`` (e.g. an interquartile range)."""
        top = [self.px(float(x), float(y)) for x, y in zip(xs, hi, strict=True)]
        bottom = [self.px(float(x), float(y)) for x, y in zip(xs, lo, strict=True)][::-1]
        layer = self.img.copy()
        cv2.fillPoly(layer, [np.array(top + bottom, np.int32)], colour)
        self.img[:] = cv2.addWeighted(layer, 0.35, self.img, 0.65, 0)
        if label:
            self._legend.append((label, colour))
        return self

    def finish(self, legend: str = "upper left") -> np.ndarray:
        """The image with its legend, in the plot's ``upper left`` or ``lower left`` corner."""
        first = self.top + 14 if legend == "upper left" else self.h - self.bottom - 10 - 18 * (len(self._legend) - 1)
        for i, (text, colour) in enumerate(self._legend):
            y = first + 18 * i
            cv2.line(self.img, (self.left + 12, y - 4), (self.left + 34, y - 4), colour, 2)
            self._text(text, (self.left + 40, y), 0.42, BLACK)
        self._legend = []
        return self.img

    def save(self, path: str, legend: str = "upper left") -> str:
        if not cv2.imwrite(path, self.finish(legend)):
            raise OSError(f"could not write {path}")
        return path


def titled(image: np.ndarray, title: str, caption: str,
           legend: Sequence[tuple[str, tuple[int, ...]]] = ()) -> np.ndarray:
    """``image`` under a band with a title, a one-line caption and a legend (coloured swatches); the image is
    widened with white where the text needs it."""
    need = max(cv2.getTextSize(title, _FONT, 0.5, 1)[0][0], cv2.getTextSize(caption, _FONT, 0.42, 1)[0][0],
               sum(30 + 8 * len(t) for t, _ in legend)) + 20
    if need > image.shape[1]:
        image = cv2.copyMakeBorder(image, 0, 0, 0, need - image.shape[1], cv2.BORDER_CONSTANT, value=(255, 255, 255))
    rows = 2 + (1 if legend else 0)
    band = np.full((18 * rows + 14, image.shape[1], 3), 255, np.uint8)
    cv2.putText(band, title, (10, 18), _FONT, 0.5, BLACK, 1, cv2.LINE_AA)
    cv2.putText(band, caption, (10, 36), _FONT, 0.42, (60, 60, 60), 1, cv2.LINE_AA)
    x = 10
    for text, colour in legend:
        cv2.rectangle(band, (x, 44), (x + 14, 56), tuple(int(c) for c in colour), -1)
        cv2.putText(band, text, (x + 20, 55), _FONT, 0.42, BLACK, 1, cv2.LINE_AA)
        x += 30 + 8 * len(text)
    return np.vstack([band, image])


def write_png(path: str, image: np.ndarray) -> str:
    if not cv2.imwrite(path, image):
        raise OSError(f"could not write {path}")
    return path
