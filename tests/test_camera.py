"""The camera driver on real video files (OpenCV's own MJPEG writer), a missing and a frozen source."""

import cv2
import numpy as np
import pytest

from drivers.camera import Camera, parse_source
from tests.conftest import wait_until


def write_video(path, frames, fps=30.0):
    h, w = frames[0].shape[:2]
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert out.isOpened()
    for f in frames:
        out.write(f)
    out.release()
    return str(path)


def moving(n=30):
    frames = []
    for i in range(n):
        img = np.zeros((120, 160, 3), np.uint8)
        cv2.circle(img, (10 + 4 * i, 60), 12, (255, 255, 255), -1)
        frames.append(img)
    return frames


def test_frames_arrive_with_capture_times_and_sequence(tmp_path):
    path = write_video(tmp_path / "moving.avi", moving())
    with Camera(path, loop_file=True) as cam:
        first = cam.wait_frame(0, timeout=3.0)
        second = cam.wait_frame(first.seq, timeout=3.0)
        assert first.image.shape == (120, 160, 3)
        assert second.seq > first.seq and second.t > first.t
        assert wait_until(lambda: cam.status().ok)


def test_missing_camera_is_reported_not_fatal(tmp_path):
    with Camera(str(tmp_path / "no-such-camera.avi"), backoff_min=0.05) as cam:
        assert wait_until(lambda: cam.status().state == "missing")
        assert "no-such-camera" in cam.status().reason and cam.latest() is None


def test_frozen_camera_is_detected(tmp_path):
    still = [np.full((120, 160, 3), 90, np.uint8)] * 10
    path = write_video(tmp_path / "still.avi", still)
    with Camera(path, loop_file=True, frozen_after_s=0.2) as cam:
        assert wait_until(lambda: cam.status().state == "frozen")
        assert cam.status().counters["frozen"] == 1 and not cam.status().ok


def test_moving_scene_is_not_frozen_and_file_end_is_reported(tmp_path):
    path = write_video(tmp_path / "moving.avi", moving(15))
    with Camera(path, frozen_after_s=0.05) as cam:
        assert wait_until(lambda: cam.status().state == "ended")
        assert cam.counters["frozen"] == 0 and cam.counters["frames"] == 15


def test_source_parsing():
    assert parse_source("0") == 0 and parse_source(2) == 2
    assert parse_source("rtsp://cam/1") == "rtsp://cam/1"
    with pytest.raises(ValueError, match="camera source is empty"):
        parse_source(" ")
