"""The video link between a drone's camera and its policy (the DJI Tello's Wi-Fi H.264 stream), and
motion blur.

:class:`VideoLink` takes each rendered frame, in capture order at the camera's rate, and applies, in
this order (:class:`~marl_land.config.VideoLinkSpec`):

1. **Codec**: H.264 encode and decode (PyAV's libx264 and libavcodec's ``h264``), ``ultrafast`` preset,
   ``zerolatency`` tune (no B-frames, no look-ahead: each frame's packet comes out at once), a key frame
   every ``gop`` frames, SPS and PPS repeated before each key frame (as the Tello does, so that a decoder
   can join at any key frame). The bitrate is the spec's at the camera's nominal size, scaled by render
   pixels / nominal pixels (the same bits per pixel). RGB goes through yuv420p and back to RGB; mono is
   the luma plane (grey chroma), and the luma is what comes back.
2. **Loss**: a Gilbert-Elliott burst model over whole frames. In the good state a frame is lost with
   ``drop_prob``, and after each good frame a burst starts with ``burst_prob``; in a burst every frame is
   lost, and after each one the burst ends with ``1 / burst_frames`` (geometric length, mean
   ``burst_frames``). The state of the first frame after :meth:`VideoLink.reset` is drawn from the
   stationary distribution, so the loss rate has no start-up transient.
3. **Delay**: ``latency`` plus Gaussian jitter of standard deviation ``jitter``, clipped at 0, then raised
   where needed so that frames never overtake each other (delivery times do not decrease).

A lost frame's packet never reaches the decoder: the following P-frames decode against a missing
reference, and libavcodec's error concealment (the last decoded picture stands in for it) gives
smeared frames until the next key frame, which is what a Tello user sees after a dropout; those frames
are delivered. Where the decoder raises or gives nothing (a P-frame with no key frame before it, e.g.
when the first key frame after :meth:`VideoLink.reset` was lost) the frame is lost as well. The encoder
gets no feedback of losses (the Tello's has none either).

Cost per frame of :meth:`VideoLink.send` with the codec (encode + decode + colour conversion, one thread
each; median of 300 frames of a moving textured pattern at 2.5 Mbit/s at the nominal size, on
the 2-core development machine while another job kept both cores busy, load average about 6): 480x360
RGB (Tello, nominal 960x720) 2.4 ms, 320x240 mono (nominal 640x480) 0.9 ms. Without the codec
(``bitrate_kbps=None``) a frame costs about 8 us.

Not modelled: packet-level loss inside a frame (a frame arrives whole or not at all; a simplification:
the Tello splits a frame into 1460-byte datagrams, and losing a few of them would corrupt part of a
picture), packet or frame reordering (frames keep their order), bitrate adaptation, rolling shutter, and
delay that depends on a frame's size (a key frame takes longer to send than a P-frame).
The figures are the spec's; their sources (or that they are assumptions) are in
:mod:`marl_land.config`'s docstrings.

Units: s, Hz, pixels, rad/s; images are (H, W, C) uint8 with C = 1 (mono) or 3 (RGB).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import cv2
import numpy as np

from marl_land.config import VideoLinkSpec

MIN_BLUR_PX = 0.5
"""Blur shorter than this (pixels over the exposure) leaves the image unchanged."""


class VideoLink:
    """One drone's video link: codec, burst loss and delay of each frame (see the module docstring).

    Args:
        spec: the link's figures.
        nominal_size: (width, height) of the camera's nominal resolution, pixels (``spec.bitrate_kbps``
            refers to it).
        render_size: (width, height) of the frames passed to :meth:`send`, pixels.
        rate_hz: frame rate, Hz (frames arrive ``1 / rate_hz`` s apart).

    Call :meth:`reset` before the first :meth:`send`.
    """

    def __init__(
        self, spec: VideoLinkSpec, nominal_size: tuple[int, int], render_size: tuple[int, int], rate_hz: float
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive and finite, got {rate_hz}")
        (nw, nh), (rw, rh) = nominal_size, render_size
        if min(nw, nh, rw, rh) < 1:
            raise ValueError(f"sizes must be positive, got nominal {nominal_size}, render {render_size}")
        self.spec = spec
        self.nominal_size = (int(nw), int(nh))
        self.render_size = (int(rw), int(rh))
        self.rate_hz = float(rate_hz)
        self.bit_rate: int | None = (
            None if spec.bitrate_kbps is None else round(spec.bitrate_kbps * 1000.0 * (rw * rh) / (nw * nh))
        )
        """Bitrate at the render size, bit/s (``None``: no codec)."""
        # 4:2:0 needs even sizes: an odd one is padded (edge pixels repeated) and cropped after decoding.
        self._coded_size = (rw + rw % 2, rh + rh % 2)
        # Burst state of the previous frame; None before the first frame (drawn from the stationary law).
        self._burst: bool | None = None
        self._index = 0
        self._last_delivery = -math.inf
        self._enc: Any = None
        self._dec: Any = None
        self._loss_rng: np.random.Generator | None = None
        self._delay_rng: np.random.Generator | None = None

    @property
    def stationary_loss(self) -> float:
        """Long-run fraction of frames the loss model drops (before any the decoder loses)."""
        s = self.spec
        b, r = s.burst_prob, 1.0 / s.burst_frames
        p_burst = b / (b + r)
        return p_burst + (1.0 - p_burst) * s.drop_prob

    def reset(self, rng: np.random.Generator) -> None:
        """Forget all state: a new encoder and decoder, the loss model's state, the frame count and the
        last delivery time. All randomness of the link comes from ``rng`` (two seeds drawn from it: the
        loss and the delay streams are separate, so turning jitter off leaves the losses unchanged)."""
        seeds = rng.integers(0, 2**63, size=2)
        self._loss_rng = np.random.default_rng(int(seeds[0]))
        self._delay_rng = np.random.default_rng(int(seeds[1]))
        self._burst = None
        self._index = 0
        self._last_delivery = -math.inf
        self._enc = self._dec = None
        if self.bit_rate is not None:
            self._enc, self._dec = self._codec()

    def send(self, image: np.ndarray, lost: bool | None = None) -> tuple[np.ndarray, float] | None:
        """Pass the next captured frame through the link.

        Args:
            image: (H, W, C) uint8 at the render size, C = 1 (mono) or 3 (RGB); frames in capture order,
                one every ``1 / rate_hz`` s.
            lost: ``True`` or ``False`` decides whether this frame is lost instead of the loss model (whose
                stream is still drawn, so the other frames' fates stay those of the seed): the detector's
                dataset loses a chosen frame to show error concealment (:mod:`marl_land.detection.dataset`).

        Returns:
            ``None`` if the frame is lost, else (the received image, same shape and dtype -- without the
            codec ``image`` itself, not a copy; its delay from capture to delivery, s, >= 0). Capture
            time + delay never decreases from one delivered frame to the next.
        """
        if self._loss_rng is None or self._delay_rng is None:
            raise RuntimeError("VideoLink.reset(rng) must be called before send()")
        w, h = self.render_size
        if (
            image.dtype != np.uint8
            or image.ndim != 3
            or image.shape[:2] != (h, w)
            or image.shape[2] not in (1, 3)
        ):
            raise ValueError(f"expected a ({h}, {w}, 1 or 3) uint8 image, got {image.shape} {image.dtype}")
        capture = self._index / self.rate_hz
        self._index += 1
        drawn = self._draw_loss()
        lost = drawn if lost is None else bool(lost)
        # Drawn for every frame, lost or not, so that one frame's fate does not shift the next one's delay.
        jitter = self.spec.jitter * float(self._delay_rng.standard_normal())

        received: np.ndarray | None = image
        if self._enc is not None:
            packets = self._encode(image)
            # A lost frame's packet never reaches the decoder (the next P-frames miss their reference).
            received = None if lost else self._decode(packets, image.shape[2])
        if lost or received is None:
            return None
        delay = max(self.spec.latency + jitter, 0.0, self._last_delivery - capture)
        self._last_delivery = max(self._last_delivery, capture + delay)
        return received, delay

    # ----------------------------------------------------------------------------------------- internals
    def _draw_loss(self) -> bool:
        """Gilbert-Elliott step for the next frame: ``True`` if the loss model drops it."""
        assert self._loss_rng is not None
        s = self.spec
        r = 1.0 / s.burst_frames
        u_state, u_drop = self._loss_rng.random(2)  # two draws every frame: a fixed stream per seed
        if self._burst is None:
            burst = bool(u_state < s.burst_prob / (s.burst_prob + r))
        elif self._burst:
            burst = bool(u_state >= r)  # the burst ends after a frame with probability r
        else:
            burst = bool(u_state < s.burst_prob)
        self._burst = burst
        return burst or bool(u_drop < s.drop_prob)

    def _codec(self) -> tuple[Any, Any]:
        """A fresh libx264 encoder and h264 decoder for the coded size (one thread each: deterministic
        output per seed and little CPU, which matters with many drones per machine)."""
        import av  # here: the link without codec needs no PyAV

        fps = Fraction(self.rate_hz).limit_denominator(1001)
        enc = av.CodecContext.create("libx264", "w")
        enc.width, enc.height = self._coded_size
        enc.pix_fmt = "yuv420p"
        enc.bit_rate = self.bit_rate
        enc.time_base = 1 / fps
        enc.framerate = fps
        enc.gop_size = self.spec.gop
        # zerolatency: no B-frames or look-ahead, so every frame's packet comes out of encode() at once;
        # repeat-headers: SPS/PPS before every key frame, as the Tello's stream has.
        enc.options = {"preset": "ultrafast", "tune": "zerolatency", "repeat-headers": "1"}
        enc.thread_count = 1
        dec = av.CodecContext.create("h264", "r")
        dec.thread_count = 1
        return enc, dec

    def _encode(self, image: np.ndarray) -> list[Any]:
        import av

        w, h = self.render_size
        cw, ch = self._coded_size
        if (cw, ch) != (w, h):
            image = np.pad(image, ((0, ch - h), (0, cw - w), (0, 0)), mode="edge")
        if image.shape[2] == 3:
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
        else:
            # Mono: the luma plane itself, chroma grey (no colour conversion of the values).
            yuv = np.full((ch * 3 // 2, cw), 128, np.uint8)
            yuv[:ch] = image[:, :, 0]
            frame = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
        frame.pts = self._index - 1
        return list(self._enc.encode(frame))

    def _decode(self, packets: list[Any], channels: int) -> np.ndarray | None:
        """Decode one frame's packets; ``None`` if the decoder raises or gives no picture."""
        import av

        frames: list[Any] = []
        for packet in packets:
            try:
                frames.extend(self._dec.decode(packet))
            except av.FFmpegError:  # e.g. a P-frame with no key frame decoded before it
                return None
        if not frames:
            return None
        frame = frames[-1]
        w, h = self.render_size
        if channels == 3:
            out = frame.to_ndarray(format="rgb24")[:h, :w]
        else:
            out = frame.to_ndarray(format="yuv420p")[:h, :w, None]  # rows 0..H-1: the luma plane
        return np.ascontiguousarray(out)


def motion_blur(image: np.ndarray, omega_camera: np.ndarray, K: np.ndarray, exposure: float) -> np.ndarray:
    """Blur ``image`` by the camera's rotation during the exposure: a line kernel along the image motion at
    the image centre.

    A static point on the optical axis, P = (0, 0, Z) in the camera frame (OpenCV: x right, y down,
    z forward), moves as dP/dt = -omega x P, so its image moves at (du/dt, dv/dt) = (-fx * omega_y,
    fy * omega_x) px/s. The kernel is a normalised line of that velocity's length times ``exposure`` (px)
    along its direction, applied with :func:`cv2.filter2D` (border replicate); one kernel for the whole
    image. Neglected: rotation about the optical axis (omega_z), which does not move the centre (its blur
    grows as omega_z * r * exposure with the distance r from the centre, so it smears the rim, not the
    centre, where a tag being approached is), and translation, which for this lab (0.5 m/s at 3 m over
    8 ms; f = 340 px, the Tello's 82.6 deg diagonal at 480x360) moves the image by 0.45 px, below the
    threshold.

    Args:
        image: (H, W, C) uint8.
        omega_camera: (3,) angular velocity of the camera in the camera frame, rad/s.
        K: 3x3 intrinsics of ``image``, pixels.
        exposure: exposure time, s.

    Returns:
        The blurred image, same shape and dtype; ``image`` itself where the blur is below 0.5 px. The
        kernel is non-negative and sums to 1, so each output value lies within the input's [min, max]
        and the image mean is kept (up to rounding and border effects).
    """
    omega = np.asarray(omega_camera, dtype=float).reshape(3)
    K = np.asarray(K, dtype=float)
    if not (np.all(np.isfinite(omega)) and math.isfinite(exposure) and exposure >= 0):
        raise ValueError(f"omega_camera and exposure must be finite (exposure >= 0), got {omega}, {exposure}")
    du, dv = -K[0, 0] * omega[1] * exposure, K[1, 1] * omega[0] * exposure  # px over the exposure
    length = math.hypot(du, dv)
    if length < MIN_BLUR_PX:
        return image
    h, w = image.shape[:2]
    # Beyond the image's diagonal the picture is a smear either way; the cap bounds the kernel's size.
    length = min(length, math.hypot(w, h))
    kernel = _line_kernel(length, math.atan2(dv, du))
    out = cv2.filter2D(image, -1, kernel, borderType=cv2.BORDER_REPLICATE)
    return out.reshape(image.shape)  # filter2D drops a trailing channel axis of 1


def _line_kernel(length: float, angle: float) -> np.ndarray:
    """A normalised line of ``length`` px at ``angle`` (rad, from +u towards +v), centred in an odd
    square kernel; samples along it are splatted bilinearly so the length acts continuously."""
    half = length / 2.0
    size = 2 * math.ceil(half) + 3  # odd, with a margin for the bilinear splat
    c = size // 2
    n = max(2, math.ceil(4 * length)) + 1  # four samples per pixel of length
    t = np.linspace(-half, half, n)
    x, y = c + t * math.cos(angle), c + t * math.sin(angle)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    kernel = np.zeros((size, size), np.float64)
    np.add.at(kernel, (y0, x0), (1 - fx) * (1 - fy))
    np.add.at(kernel, (y0, x0 + 1), fx * (1 - fy))
    np.add.at(kernel, (y0 + 1, x0), (1 - fx) * fy)
    np.add.at(kernel, (y0 + 1, x0 + 1), fx * fy)
    return (kernel / kernel.sum()).astype(np.float32)
