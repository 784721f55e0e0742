"""Camera frame sources for the tracker: RealSense, OpenCV device, a folder
of images, a video file.  Each yields ``Frame``s (grayscale uint8 and the
wall-clock time of capture, s); the camera packages (cv2, pyrealsense2)
are optional and imported on use."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from vib2move_drake.devices.tags import CameraModel

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclasses.dataclass(frozen=True)
class Frame:
    image: np.ndarray   # (h, w) uint8
    time: float         # s, wall clock (epoch) at capture
    name: str = ""


def _gray(image) -> np.ndarray:
    import cv2  # optional (hardware extra): imported on use
    if image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    return image


class ImageFolderSource:
    """The images of a folder in name order, optionally paced at ``fps``."""

    def __init__(self, folder, fps: float | None = None, clock=time.time):
        self.paths = sorted(p for p in Path(folder).iterdir()
                            if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.paths:
            raise ValueError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in "
                             f"{folder}")
        self._period = 1.0 / fps if fps else 0.0
        self._clock = clock

    def __iter__(self):
        import cv2  # optional (hardware extra): imported on use
        for path in self.paths:
            start = self._clock()
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise ValueError(f"cannot read image {path}")
            yield Frame(image, start, path.name)
            if self._period:
                time.sleep(max(0.0, self._period - (self._clock() - start)))

    def close(self):
        pass


class OpenCvSource:
    """A video file or a camera device (``index``) through cv2.VideoCapture."""

    def __init__(self, target, width=None, height=None, fps=None):
        import cv2  # optional (hardware extra): imported on use
        self._capture = cv2.VideoCapture(target)
        if not self._capture.isOpened():
            raise ValueError(f"OpenCV cannot open camera/video {target!r}")
        for prop, value in ((cv2.CAP_PROP_FRAME_WIDTH, width),
                            (cv2.CAP_PROP_FRAME_HEIGHT, height),
                            (cv2.CAP_PROP_FPS, fps)):
            if value and isinstance(target, int):
                self._capture.set(prop, value)
        self._name = str(target)

    def __iter__(self):
        index = 0
        while True:
            ok, image = self._capture.read()
            if not ok:
                return
            yield Frame(_gray(image), time.time(), f"{self._name}#{index}")
            index += 1

    def close(self):
        self._capture.release()


class RealSenseSource:
    """Colour frames of an Intel RealSense (D415) through pyrealsense2."""

    def __init__(self, width=1280, height=720, fps=30):
        try:  # optional (the realsense extra): imported on use
            import pyrealsense2 as rs
        except ImportError as error:
            raise ImportError("the RealSense source needs pyrealsense2: pip "
                              "install 'vib2move-drake[realsense]'") from error
        self._rs = rs
        self._pipeline = rs.pipeline()
        config = rs.config()
        config.enable_stream(rs.stream.color, int(width), int(height),
                             rs.format.bgr8, int(fps))
        self._profile = self._pipeline.start(config)

    def camera_model(self) -> CameraModel:
        """The colour stream's factory intrinsics."""
        stream = self._profile.get_stream(self._rs.stream.color)
        i = stream.as_video_stream_profile().get_intrinsics()
        return CameraModel(i.fx, i.fy, i.ppx, i.ppy, i.width, i.height,
                           tuple(i.coeffs) if any(i.coeffs) else ())

    def __iter__(self):
        index = 0
        while True:
            frames = self._pipeline.wait_for_frames()
            color = frames.get_color_frame()
            if not color:
                continue
            yield Frame(_gray(np.asanyarray(color.get_data())), time.time(),
                        f"realsense#{index}")
            index += 1

    def close(self):
        self._pipeline.stop()


def open_source(spec: str, width=1280, height=720, fps: float | None = 30.0):
    """``realsense``, ``opencv:N``, a folder of images, or a video file."""
    if spec == "realsense":
        return RealSenseSource(width, height, fps or 30)
    if spec.startswith("opencv:"):
        try:
            index = int(spec.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"camera source {spec!r}: expected opencv:N "
                             f"with N a device number") from None
        return OpenCvSource(index, width, height, fps)
    path = Path(spec)
    if path.is_dir():
        return ImageFolderSource(path, fps)
    if path.is_file():
        return OpenCvSource(str(path))
    raise ValueError(f"camera source {spec!r}: expected realsense, opencv:N, "
                     f"a folder of images or a video file")
