"""The Tello's video link: RGB frames -> H.264 Annex B -> UDP datagrams of at most 1460 bytes.

The Tello streams raw H.264 (no container) to port 11111 of its client, each encoded frame split into
datagrams of 1460 bytes and a shorter last one, SPS and PPS repeated before every key frame so that a
decoder can join at any key frame. djitellopy reads it with PyAV (``av.open("udp://@0.0.0.0:11111")``).
The encoder here is PyAV's libx264 (the ffmpeg that PyAV's wheels ship), tuned for latency: ``ultrafast``
preset, ``zerolatency`` tune (no B-frames, no look-ahead), one key frame a second.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from fractions import Fraction

import numpy as np

PACKET_SIZE = 1460
"""Largest video datagram the Tello sends, bytes."""
VIDEO_PORT = 11111
FPS = 30
BITRATE = 3_000_000
"""bit/s; the Tello's ``setbitrate`` offers 1-5 Mbit/s, its automatic choice is about this much at 720p."""


def packets(data: bytes, size: int = PACKET_SIZE) -> Iterator[bytes]:
    """Split one encoded frame into datagrams of ``size`` bytes and a shorter last one."""
    for start in range(0, len(data), size):
        yield data[start : start + size]


class Encoder:
    """H.264 encoder of ``width`` x ``height`` RGB frames at ``fps`` (Annex B byte stream out).

    Args:
        width, height: frame size, pixels (even).
        fps: nominal frame rate, frames/s (the time base of the stream).
        gop: frames between key frames.
    """

    def __init__(self, width: int = 960, height: int = 720, fps: int = FPS, gop: int = FPS) -> None:
        import av

        self._av = av
        self.width, self.height = width, height
        ctx = av.CodecContext.create("libx264", "w")
        ctx.width, ctx.height = width, height
        ctx.pix_fmt = "yuv420p"
        ctx.time_base = Fraction(1, fps)
        ctx.framerate = Fraction(fps, 1)
        ctx.bit_rate = BITRATE
        ctx.gop_size = gop
        ctx.options = {"preset": "ultrafast", "tune": "zerolatency", "repeat-headers": "1"}
        ctx.thread_count = 1
        self.ctx = ctx
        self._pts = 0

    def encode(self, rgb: np.ndarray) -> bytes:
        """Encode one HxWx3 uint8 RGB frame (HxW or HxWx1 mono is repeated to RGB); returns its Annex B
        bytes (with zerolatency every frame comes out at once)."""
        if rgb.ndim == 3 and rgb.shape[2] == 1:
            rgb = rgb[:, :, 0]
        if rgb.ndim == 2:
            rgb = np.repeat(rgb[:, :, None], 3, axis=2)
        frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        frame.pts = self._pts
        self._pts += 1
        return b"".join(bytes(p) for p in self.ctx.encode(frame))

    def close(self) -> None:
        """Flush the encoder (the bytes of delayed frames are dropped: a live link does not wait)."""
        with contextlib.suppress(Exception):  # closing a live link: nothing to report
            self.ctx.encode(None)
