"""What the camera source needs from MediaPipe and OpenCV, kept apart from the source.

Both come with the ``[camera]`` extra and are imported only when a camera or a video
is opened; a missing one is one line naming the extra (exit 1). The protocols
(:class:`HandDetector`, :class:`FrameReader`) are what the source drives, so a test can
give it scripted detections and frames instead.
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from app.streams.base import StreamError, StreamUnavailableError
from app.streams.spec import SourceSpec

MAX_FRAME_PIXELS = 3840 * 2160  # a video larger than 4K is refused (memory per frame)
EXTRA_HINT = "pip install -e '.[camera]' (mediapipe 0.10.14 and OpenCV)"


@dataclass(frozen=True)
class Detection:
    """One hand in a frame: world landmarks (21, 3) m, image landmarks (21, 3) (x, y as
    fractions of the width and height, z relative depth), the detector's score."""

    world: np.ndarray
    image: np.ndarray
    score: float
    label: str = ""  # the detector's handedness guess, shown in the status only


class HandDetector(Protocol):
    def detect(self, rgb: np.ndarray) -> list[Detection]: ...

    def close(self) -> None: ...


class FrameReader(Protocol):
    fps: float | None  # the clip's frame rate; None for a live camera

    def read(self) -> np.ndarray | None: ...  # RGB (h, w, 3) uint8; None: no frame

    def close(self) -> None: ...


def missing_extra(spec: SourceSpec, module: str) -> StreamUnavailableError:
    return StreamUnavailableError(f"{spec}: {module} is not installed; {EXTRA_HINT}")


def import_cv2(spec: SourceSpec) -> Any:
    try:
        import cv2
    except ImportError:
        raise missing_extra(spec, "OpenCV (cv2)") from None
    # OpenCV logs every backend it tries to stderr; our one-line errors say what failed.
    with contextlib.suppress(AttributeError):
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    return cv2


def import_hands(spec: SourceSpec) -> Any:
    try:
        from mediapipe.python.solutions import hands
    except ImportError:
        raise missing_extra(spec, "mediapipe") from None
    return hands


class MediaPipeHands:
    """MediaPipe's legacy Hands solution (its models ship inside the 0.10.14 wheel, so
    nothing is downloaded). ``video=True`` tracks the hand from frame to frame, which
    skips the palm detector while a hand is followed."""

    def __init__(
        self,
        spec: SourceSpec,
        *,
        model: int = 1,
        confidence: float = 0.5,
        video: bool = True,
        max_hands: int = 1,
    ) -> None:
        self._hands = import_hands(spec).Hands(
            static_image_mode=not video,
            max_num_hands=max_hands,
            model_complexity=model,
            min_detection_confidence=confidence,
            min_tracking_confidence=confidence,
        )

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        result = self._hands.process(rgb)
        if not result.multi_hand_world_landmarks:
            return []
        out = []
        for world, image, handed in zip(
            result.multi_hand_world_landmarks,
            result.multi_hand_landmarks,
            result.multi_handedness,
            strict=False,
        ):
            cls = handed.classification[0]
            out.append(
                Detection(
                    np.array([[p.x, p.y, p.z] for p in world.landmark], dtype=float),
                    np.array([[p.x, p.y, p.z] for p in image.landmark], dtype=float),
                    float(cls.score),
                    str(cls.label),
                )
            )
        return out

    def close(self) -> None:
        self._hands.close()


class OpenCvReader:
    """Frames of a camera (``int`` device) or a video file, as RGB."""

    def __init__(self, spec: SourceSpec, device: int | str, width: int, height: int) -> None:
        cv2 = import_cv2(spec)
        self._cv2 = cv2
        if isinstance(device, int) and sys.platform.startswith("linux"):
            if not Path(f"/dev/video{device}").exists():
                raise StreamUnavailableError(f"{spec}: no camera (no /dev/video{device})")
        self._cap = cv2.VideoCapture(device)
        if not self._cap.isOpened():
            self._cap.release()
            if isinstance(device, int):
                raise StreamUnavailableError(
                    f"{spec}: no camera at index {device} (OpenCV could not open it)"
                )
            raise StreamError(f"{spec}: not a video OpenCV can read")
        if isinstance(device, int):
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
            self.fps: float | None = None
        else:
            size = self._cap.get(cv2.CAP_PROP_FRAME_WIDTH) * self._cap.get(
                cv2.CAP_PROP_FRAME_HEIGHT
            )
            if size > MAX_FRAME_PIXELS:
                self._cap.release()
                raise StreamError(f"{spec}: frames larger than 3840x2160 are not read")
            fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
            self.fps = fps if 1.0 <= fps <= 1000.0 else 30.0

    def read(self) -> np.ndarray | None:
        ok, frame = self._cap.read()
        if not ok or frame is None or frame.ndim != 3 or frame.size > 3 * MAX_FRAME_PIXELS:
            return None
        return self._cv2.cvtColor(frame, self._cv2.COLOR_BGR2RGB)

    def rewind(self) -> bool:
        return bool(self._cap.set(self._cv2.CAP_PROP_POS_FRAMES, 0))

    def close(self) -> None:
        self._cap.release()
