"""``camera[:INDEX]`` and ``video:PATH`` -- hand keypoints from a webcam or a video file.

Each frame (OpenCV capture, RGB) goes to a hand detector (MediaPipe Hands, the
``[camera]`` extra: ``pip install -e '.[camera]'``); the hand it finds becomes one
``keypoints`` sample: its 21 world landmarks (metres, MediaPipe's order, see
:mod:`app.streams.keypoints`) followed by its 21 image landmarks (centred, in image
heights, :mod:`app.streams.keypoint_image`), with the detection score as
``Sample.confidence``. The
pipeline turns those into the hand posture (:mod:`app.streams.keypoint_stage`), so a
recording keeps the raw keypoints and a replay can retarget them again.

* **No hand in view**: nothing is emitted and the frame is counted as ``no_hand`` (the
  hand holds its last posture, as on a glove's invalid sample; after 200 ms the stream
  is ``lost`` and recovers when the hand comes back).
* **A second hand** is ignored. By default (``hands=1``) MediaPipe tracks one hand and
  never reports another: it keeps the hand it found until that one leaves the view.
  With ``hands=2`` both are detected and the source keeps following the one it
  followed (the wrist nearest in the image), else the most confident, and the status
  line says which one it follows and that it ignores the other; detecting two hands
  runs MediaPipe's palm detector on every frame, about twice the time per frame.

``received_at`` is taken when the frame was captured, so the pipeline's latency is
capture to joint angles (detection and fit included). A camera's ``t`` is that capture
time; a video's is its frame clock (frame / fps), paced like the clip unless
``realtime=0`` (as fast as consumed); the stream finishes at the clip's end unless
``loop=1``.

Options: ``hand=right|left``, ``model=0|1`` (MediaPipe's lite or full landmark model,
default 1), ``hands=1|2`` (see above), ``confidence`` (minimum detection score, default
0.5), ``calibration=PATH``
(a keypoint calibration YAML), ``filter=0|1`` (the One-Euro filter, default on),
``fov`` (the camera's vertical field of view the fit assumes, degrees, default 50);
camera: ``width``/``height`` (default 640x480); video: ``realtime``, ``loop``.

MediaPipe and OpenCV stay behind two small protocols in :mod:`.camera_io`.

:attr:`CameraSource.preview` is a small copy of the last frame with the landmarks drawn
and the detection score, refreshed at most :data:`PREVIEW_HZ` times a second, for the
dashboard's source panel.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from app.streams.base import QueueSource, Sample, StreamError
from app.streams.drops import DropReason
from app.streams.keypoint_image import IMAGE_CHANNELS, image_landmarks
from app.streams.keypoint_stage import KeypointSettings
from app.streams.keypoints import KEYPOINT_CHANNELS, N_LANDMARKS
from app.streams.sources.camera_io import (
    Detection,
    FrameReader,
    HandDetector,
    MediaPipeHands,
    OpenCvReader,
    import_cv2,
    import_hands,
)
from app.streams.spec import (
    SourceSpec,
    option_bool,
    option_choice,
    option_float,
    option_int,
)

# What a sample carries: the world landmarks, then the image ones (the fit uses both).
CAMERA_CHANNELS: tuple[str, ...] = KEYPOINT_CHANNELS + IMAGE_CHANNELS
PREVIEW_HZ = 10.0
PREVIEW_HEIGHT = 180  # pixels: small in the source panel
# Landmark pairs drawn on the preview (MediaPipe's hand connections).
BONES: tuple[tuple[int, int], ...] = (
    (0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (5, 6), (6, 7), (7, 8), (5, 9), (9, 10),
    (10, 11), (11, 12), (9, 13), (13, 14), (14, 15), (15, 16), (13, 17), (0, 17),
    (17, 18), (18, 19), (19, 20),
)  # fmt: skip


@dataclass(frozen=True)
class Preview:
    image: np.ndarray  # RGB uint8, PREVIEW_HEIGHT high, landmarks drawn
    confidence: float | None  # the followed hand's score; None: no hand in this frame
    hands: int  # hands in the frame
    t: float


def draw_preview(rgb: np.ndarray, detections: list[Detection], followed: int | None) -> np.ndarray:
    """A ``PREVIEW_HEIGHT``-high copy of the frame, the followed hand's landmarks in
    green and an ignored hand's in grey (nearest-neighbour scaling: numpy only)."""
    h, w = rgb.shape[:2]
    out_h = PREVIEW_HEIGHT
    out_w = max(1, round(w * out_h / h))
    rows = (np.arange(out_h) * h // out_h).clip(0, h - 1)
    cols = (np.arange(out_w) * w // out_w).clip(0, w - 1)
    image = np.ascontiguousarray(rgb[rows][:, cols])
    for i, det in enumerate(detections):
        colour = (40, 230, 90) if i == followed else (160, 160, 160)
        px = np.column_stack([det.image[:, 0] * out_w, det.image[:, 1] * out_h])
        for a, b in BONES:
            _line(image, px[a], px[b], colour)
    return image


def _line(image: np.ndarray, a: np.ndarray, b: np.ndarray, colour: tuple[int, int, int]) -> None:
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]), 1.0)) + 1
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or n > 4096:
        return
    xs = np.linspace(a[0], b[0], n).round().astype(int)
    ys = np.linspace(a[1], b[1], n).round().astype(int)
    keep = (xs >= 0) & (xs < image.shape[1] - 1) & (ys >= 0) & (ys < image.shape[0] - 1)
    xs, ys = xs[keep], ys[keep]
    for dx, dy in ((0, 0), (1, 0), (0, 1)):  # two pixels wide
        image[ys + dy, xs + dx] = colour


class CameraSource(QueueSource):
    """A camera or a video through a hand detector; see the module doc."""

    def __init__(
        self,
        name: str,
        reader: FrameReader,
        detector: HandDetector,
        *,
        settings: KeypointSettings | None = None,
        realtime: bool = True,
        loop: bool = False,
        finite: bool = False,
    ) -> None:
        super().__init__(name, block_when_full=not realtime)
        self._reader = reader
        self._detector = detector
        self.keypoint_settings = settings or KeypointSettings()
        self.realtime = realtime
        self.loop = loop
        self._finite = finite
        self.nominal_rate_hz = reader.fps
        self.no_hand_frames = 0
        self.ignored_hand_frames = 0
        self.frames = 0
        self._followed_wrist: np.ndarray | None = None
        self._preview: Preview | None = None
        self._preview_at = -1.0
        self._preview_lock = threading.Lock()
        self._set_status(f"{name}: waiting for the first frame")

    @property
    def preview(self) -> Preview | None:
        with self._preview_lock:
            return self._preview

    def choose(self, detections: list[Detection]) -> int | None:
        """Index of the hand to follow: the one nearest the hand followed so far, else
        the most confident."""
        if not detections:
            return None
        if self._followed_wrist is not None and len(detections) > 1:
            dist = [
                float(np.linalg.norm(d.image[0, :2] - self._followed_wrist)) for d in detections
            ]
            return int(np.argmin(dist))
        return int(np.argmax([d.score for d in detections]))

    def handle_frame(self, rgb: np.ndarray, t: float, received_at: float) -> Sample | None:
        """Detect, choose, emit (or count the dropout) one frame; the reader loop calls
        this, and tests with a fake detector can too."""
        self.frames += 1
        detections = self._detector.detect(rgb)
        index = self.choose(detections)
        self._update_preview(rgb, detections, index, t)
        if index is None:
            self._followed_wrist = None
            self.no_hand_frames += 1
            self._drop(DropReason.NO_HAND)
            self._set_status(f"{self.name}: no hand in view ({self.no_hand_frames} frames)")
            return None
        det = detections[index]
        self._followed_wrist = det.image[0, :2].copy()
        if len(detections) > 1:
            self.ignored_hand_frames += 1
            side = "left" if det.image[0, 0] < 0.5 else "right"
            self._set_status(
                f"{self.name}: {len(detections)} hands in view; following the one on the "
                f"{side} of the image (score {det.score:.2f}), ignoring the other"
            )
        else:
            self._set_status(f"{self.name}: following one hand (score {det.score:.2f})")
        if det.world.shape != (N_LANDMARKS, 3) or det.image.shape != (N_LANDMARKS, 3):
            self._drop(DropReason.WRONG_LENGTH)
            return None
        height, width = rgb.shape[:2]
        image = image_landmarks(det.image, width, height)
        sample = Sample(
            t,
            np.concatenate([det.world.reshape(-1), image.reshape(-1)]).astype(float),
            CAMERA_CHANNELS,
            "keypoints",
            received_at,
            confidence=det.score,
        )
        return sample if self._emit(sample) else None

    def _update_preview(
        self, rgb: np.ndarray, detections: list[Detection], index: int | None, t: float
    ) -> None:
        now = time.perf_counter()
        if now - self._preview_at < 1.0 / PREVIEW_HZ:
            return
        self._preview_at = now
        confidence = detections[index].score if index is not None else None
        preview = Preview(draw_preview(rgb, detections, index), confidence, len(detections), t)
        with self._preview_lock:
            self._preview = preview

    def _run(self) -> None:
        fps = self._reader.fps
        period = 1.0 / fps if fps else 0.0
        start = time.perf_counter()
        index = 0
        offset = 0.0  # grows by the clip's length on every loop: the clock keeps rising
        while not self._stop.is_set():
            rgb = self._reader.read()
            received_at = time.perf_counter()
            if rgb is None:
                if not self._finite:  # a camera that stopped delivering: wait, retry
                    self._set_status(f"{self.name}: the camera delivers no frames")
                    self._stop.wait(0.05)
                    continue
                rewind = getattr(self._reader, "rewind", None)
                if self.loop and index > 0 and rewind is not None and rewind():
                    offset += index * period
                    start, index = time.perf_counter(), 0
                    continue
                self._set_status(f"{self.name}: end of the clip ({self.frames} frames)")
                self._finish()
                return
            t = offset + index * period if fps else received_at
            index += 1
            self.handle_frame(rgb, t, received_at)
            if self.realtime and fps:
                delay = start + index * period - time.perf_counter()
                if delay > 0:
                    self._stop.wait(delay)

    def close(self) -> None:
        # The reader thread may be inside detect(): close() joins it before the detector
        # and the capture are released.
        super().close()
        self._detector.close()
        self._reader.close()


@dataclass(frozen=True)
class DetectorOptions:
    model: int = 1
    confidence: float = 0.5
    max_hands: int = 1


def camera_settings(spec: SourceSpec) -> tuple[KeypointSettings, DetectorOptions]:
    """Keypoint settings and MediaPipe's options from the spec's options."""
    hand = option_choice(spec, "hand", "right", ("right", "left"))
    options = DetectorOptions(
        option_int(spec, "model", 1, (0, 1)),
        option_float(spec, "confidence", 0.5, 0.05, 0.99),
        option_int(spec, "hands", 1, (1, 2)),
    )
    settings = KeypointSettings(hand=hand)
    path = spec.options.get("calibration")
    if path:
        settings = replace(KeypointSettings.load(path), hand=hand)
    if not option_bool(spec, "filter", True):
        settings = replace(settings, min_cutoff_hz=None)
    fov = option_float(spec, "fov", settings.fit.fov_deg, 10.0, 150.0)
    settings = replace(settings, fit=replace(settings.fit, fov_deg=fov))
    return settings, options


def _detector(spec: SourceSpec, options: DetectorOptions) -> MediaPipeHands:
    return MediaPipeHands(
        spec,
        model=options.model,
        confidence=options.confidence,
        video=True,
        max_hands=options.max_hands,
    )


def open_camera(spec: SourceSpec) -> CameraSource:
    settings, options = camera_settings(spec)
    width = option_int(spec, "width", 640, lo=16, hi=3840)
    height = option_int(spec, "height", 480, lo=16, hi=2160)
    import_cv2(spec)
    import_hands(spec)  # a missing extra is named before the camera is looked for
    reader = OpenCvReader(spec, int(spec.target or 0), width, height)
    try:
        detector = _detector(spec, options)
    except BaseException:
        reader.close()
        raise
    return CameraSource(str(spec), reader, detector, settings=settings)


def open_video(spec: SourceSpec) -> CameraSource:
    path = Path(spec.target)
    if not path.is_file():
        raise StreamError(f"{spec}: no such video file")
    settings, options = camera_settings(spec)
    realtime = option_bool(spec, "realtime", True)
    loop = option_bool(spec, "loop", False)
    import_cv2(spec)  # the missing extra first: one line whatever is missing
    import_hands(spec)
    reader = OpenCvReader(spec, str(path), 0, 0)
    try:
        detector = _detector(spec, options)
    except BaseException:
        reader.close()
        raise
    return CameraSource(
        str(spec), reader, detector, settings=settings, realtime=realtime, loop=loop, finite=True
    )
