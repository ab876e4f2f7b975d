"""The video link (H.264 codec, Gilbert-Elliott frame loss, delay) and motion blur."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from marl_land.config import VideoLinkSpec
from marl_land.envs.video_link import VideoLink, motion_blur

RATE = 30.0
TELLO = (960, 720)
"""The Tello's nominal size, to which the spec's bitrate refers."""
OV7251 = (640, 480)
NO_LOSS = {"drop_prob": 0.0, "burst_prob": 0.0}


def texture(k: int = 0, size: tuple[int, int] = (480, 360), channels: int = 3) -> np.ndarray:
    """An AprilTag-like test image: a 20 px checkerboard, an 8x8 block code in the middle and a brightness
    gradient, all moving 2 px per frame ``k`` to the right; in RGB a smooth colour tint on top (strong
    colour edges would measure 4:2:0 chroma subsampling rather than the codec)."""
    w, h = size
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    g = np.where(((xx - 2 * k) // 20 + yy // 20) % 2 == 1, 200.0, 40.0)
    code = (np.random.default_rng(5).random((8, 8)) > 0.5) * 215.0 + 20.0
    code[0, :] = code[-1, :] = code[:, 0] = code[:, -1] = 20.0  # the tag's black border
    side = w // 4
    code = cv2.resize(code, (side, side), interpolation=cv2.INTER_NEAREST)
    y0, x0 = h // 2 - side // 2, (w // 2 - side // 2 + 2 * k) % (w - side)  # wraps on small images
    g[y0 : y0 + side, x0 : x0 + side] = code
    g = 0.8 * g + 40.0 * xx / w
    if channels == 1:
        return np.clip(g, 0, 255).astype(np.uint8)[:, :, None]
    return np.clip(np.stack([g + 30 * xx / w, g, g + 30 * yy / h], -1), 0, 255).astype(np.uint8)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio of two uint8 images, dB."""
    mse = float(np.mean((a.astype(float) - b.astype(float)) ** 2))
    return math.inf if mse == 0 else 10.0 * math.log10(255.0**2 / mse)


def link(spec: VideoLinkSpec, nominal=TELLO, render=(480, 360), seed: int = 0) -> VideoLink:
    out = VideoLink(spec, nominal, render, RATE)
    out.reset(np.random.default_rng(seed))
    return out


def stream(vl: VideoLink, frames: list[np.ndarray]) -> list[tuple[np.ndarray, float] | None]:
    return [vl.send(f) for f in frames]


def force_losses(vl: VideoLink, lost: set[int]) -> None:
    """Replace the link's loss draw: frame k (since reset) is dropped iff k is in ``lost``."""
    count = iter(range(10**9))
    vl._draw_loss = lambda: next(count) in lost  # type: ignore[method-assign]


# ---------------------------------------------------------------------------------------------- codec
def test_bitrate_scales_with_render_pixels() -> None:
    spec = VideoLinkSpec(bitrate_kbps=2500.0)
    assert link(spec, render=(480, 360)).bit_rate == 625_000  # 2.5 Mbit/s x 1/4 of the pixels
    assert link(VideoLinkSpec(bitrate_kbps=None)).bit_rate is None


# Thresholds from the measured figures (libx264 of PyAV 18.1, frames 1..59 after the first key frame):
# RGB at 480x360 at 2.5 Mbit/s (625 kbit/s after scaling; the 3 Mbit/s default only raises PSNR) gives
# 38.8 dB at least (median 44.1 moving, 45.4 static: the ceiling of the rgb24 -> yuv420p -> rgb24
# conversion alone); mono at 320x240 gives 46.8 dB at least. At a tenth of the bitrate the moving
# pattern's median falls to 30.0 dB (RGB) and 37.2 dB (mono), 14 and 36 dB lower. So the floors keep
# 3-5 dB of margin (x264 versions differ a little)
# and the 8 dB drop asked for is well inside the measured gap.
@pytest.mark.parametrize(
    ("channels", "nominal", "render", "floor_db"),
    [(3, TELLO, (480, 360), 36.0), (1, OV7251, (320, 240), 42.0)],
)
@pytest.mark.slow
def test_codec_quality_and_bitrate(channels: int, nominal, render, floor_db: float) -> None:
    n = 60
    static = [texture(0, render, channels)] * n
    moving = [texture(k, render, channels) for k in range(n)]
    medians = {}
    for kbps in (2500.0, 250.0):
        for name, frames in (("static", static), ("moving", moving)):
            out = stream(link(VideoLinkSpec(bitrate_kbps=kbps, **NO_LOSS), nominal, render), frames)
            assert all(o is not None for o in out)  # nothing lost without loss
            for o, f in zip(out, frames, strict=True):
                assert o[0].shape == f.shape and o[0].dtype == np.uint8
                assert o[0].flags.c_contiguous
            db = [psnr(o[0], f) for o, f in zip(out, frames, strict=True)]
            if kbps == 2500.0:
                assert min(db[1:]) > floor_db, (name, min(db[1:]))
            medians[kbps, name] = float(np.median(db[1:]))
            if name == "moving" and kbps == 2500.0:
                # Each delivered frame is the one sent, not a neighbour (the decoder adds no frame delay).
                for k in range(1, n):
                    assert psnr(out[k][0], moving[k]) > psnr(out[k][0], moving[k - 1]) + 5.0, k
    assert medians[250.0, "moving"] < medians[2500.0, "moving"] - 8.0, medians


@pytest.mark.parametrize("channels", [1, 3])
def test_codec_odd_size_keeps_shape(channels: int) -> None:
    frame = texture(0, (161, 121), channels)
    out = link(VideoLinkSpec(**NO_LOSS), render=(161, 121)).send(frame)
    assert out is not None and out[0].shape == frame.shape
    assert psnr(out[0], frame) > 25.0


# ------------------------------------------------------------------- lost frames with the codec on
@pytest.mark.slow
def test_lost_p_frame_smears_until_next_key_frame() -> None:
    """A lost frame's packet does not reach the decoder: the next P-frames decode against a missing
    reference and are delivered smeared (libavcodec's concealment) until the key frame at ``gop``, from
    which the pictures are exactly those of a link that lost nothing."""
    spec = VideoLinkSpec(gop=30, **NO_LOSS)
    frames = [texture(k) for k in range(40)]
    ref = stream(link(spec), frames)
    vl = link(spec)
    force_losses(vl, {10})
    out = stream(vl, frames)
    assert out[10] is None
    for k in (*range(10), *range(30, 40)):
        assert out[k] is not None and np.array_equal(out[k][0], ref[k][0]), k
    for k in range(11, 30):
        assert out[k] is not None, k  # concealed, delivered
        assert psnr(out[k][0], frames[k]) < psnr(ref[k][0], frames[k]) - 10.0, k  # measured: ~30 dB lower


def test_lost_key_frame_loses_frames_until_next_key_frame() -> None:
    """Without a key frame the decoder has no SPS/PPS or reference: it raises, and those frames are lost."""
    vl = link(VideoLinkSpec(gop=10, **NO_LOSS))
    force_losses(vl, {0})
    out = stream(vl, [texture(k) for k in range(15)])
    assert all(o is None for o in out[:10])
    assert all(o is not None for o in out[10:])


def test_codec_run_is_deterministic_per_seed() -> None:
    frames = [texture(k, (160, 120)) for k in range(40)]
    spec = VideoLinkSpec(drop_prob=0.1, burst_prob=0.05, burst_frames=3.0)

    def run(seed: int) -> list:
        return stream(link(spec, render=(160, 120), seed=seed), frames)

    a, b = run(3), run(3)
    assert [o is None for o in a] == [o is None for o in b]
    for x, y in zip(a, b, strict=True):
        assert x is None or (np.array_equal(x[0], y[0]) and x[1] == y[1])


# ------------------------------------------------------------------------------------ loss (no codec)
def loss_sequence(spec: VideoLinkSpec, n: int, seed: int) -> np.ndarray:
    """Whether each of n frames was lost, with the codec off (a 2x2 image: the size does not matter)."""
    vl = link(spec.model_copy(update={"bitrate_kbps": None}), nominal=(2, 2), render=(2, 2), seed=seed)
    frame = np.zeros((2, 2, 1), np.uint8)
    return np.array([vl.send(frame) is None for _ in range(n)])


def runs_of(lost: np.ndarray) -> np.ndarray:
    """Lengths of the runs of consecutive lost frames."""
    edges = np.diff(np.concatenate([[0], lost.astype(int), [0]]))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


@pytest.mark.parametrize(
    ("spec", "n"),
    [
        (VideoLinkSpec(), 100_000),  # the defaults: long bursts, few of them, so more frames
        (VideoLinkSpec(drop_prob=0.05, burst_prob=0.03, burst_frames=4.0), 20_000),
        (VideoLinkSpec(drop_prob=0.0, burst_prob=0.01, burst_frames=6.0), 50_000),
    ],
)
@pytest.mark.slow
def test_loss_matches_gilbert_elliott(spec: VideoLinkSpec, n: int) -> None:
    """The burst state is a two-state Markov chain with P(good -> burst) = b, P(burst -> good) = r =
    1 / burst_frames, so P(burst) = b / (b + r), and the loss rate is p = P(burst) + P(good) d.

    Its tolerance: X_k = d + (1 - d) S_k + independent drop noise, and Cov(S_0, S_k) = P(burst) P(good)
    lambda^k with lambda = 1 - b - r, so the variance of the mean over n frames is sigma^2 / n with
    sigma^2 = p (1 - p) + 2 (1 - d)^2 P(burst) P(good) lambda / (1 - lambda); 4.5 sigma / sqrt(n).

    Runs of lost frames: a run starts at a kept frame (which is in the good state) followed by a lost one,
    at rate P(good) (1 - d) (b + (1 - b) d), so the mean run is p over that rate (d = 0: burst_frames).
    A kept frame is in the good state, so runs are independent and identically distributed: their mean's
    tolerance is 4.5 times their sample standard deviation / sqrt(number of runs).
    """
    b, r, d = spec.burst_prob, 1.0 / spec.burst_frames, spec.drop_prob
    pi_b = b / (b + r)
    pi_g = 1.0 - pi_b
    p = pi_b + pi_g * d
    lam = 1.0 - b - r
    sigma2 = p * (1 - p) + 2 * (1 - d) ** 2 * pi_b * pi_g * lam / (1 - lam)
    assert link(spec).stationary_loss == pytest.approx(p)

    lost = loss_sequence(spec, n, seed=11)
    assert abs(lost.mean() - p) < 4.5 * math.sqrt(sigma2 / n), (lost.mean(), p)

    runs = runs_of(lost)
    mean_run = p / (pi_g * (1 - d) * (b + (1 - b) * d))
    if d == 0:
        assert mean_run == pytest.approx(spec.burst_frames)
    assert abs(runs.mean() - mean_run) < 4.5 * runs.std() / math.sqrt(len(runs)), (runs.mean(), mean_run)


def test_no_loss_without_loss_probabilities() -> None:
    assert not loss_sequence(VideoLinkSpec(**NO_LOSS), 5000, seed=1).any()


def test_loss_sequence_per_seed() -> None:
    spec = VideoLinkSpec()
    a = loss_sequence(spec, 5000, seed=7)
    assert np.array_equal(a, loss_sequence(spec, 5000, seed=7))
    assert not np.array_equal(a, loss_sequence(spec, 5000, seed=8))
    # reset() forgets everything: the same link replays the same sequence from the same seed.
    vl = link(spec.model_copy(update={"bitrate_kbps": None}), (2, 2), (2, 2), seed=7)
    frame = np.zeros((2, 2, 1), np.uint8)
    first = [vl.send(frame) for _ in range(500)]
    vl.reset(np.random.default_rng(7))
    assert [vl.send(frame) for _ in range(500)] == first
    # The delay's randomness is a separate stream: jitter does not change which frames are lost.
    assert np.array_equal(a, loss_sequence(spec.model_copy(update={"jitter": 0.0}), 5000, seed=7))


# ----------------------------------------------------------------------------------------------- delay
def delays(spec: VideoLinkSpec, n: int, seed: int, rate: float = RATE) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices and delays of the delivered frames, codec off."""
    vl = VideoLink(spec.model_copy(update={"bitrate_kbps": None}), (2, 2), (2, 2), rate)
    vl.reset(np.random.default_rng(seed))
    frame = np.zeros((2, 2, 3), np.uint8)
    out = [(k, o[1]) for k in range(n) if (o := vl.send(frame)) is not None]
    k, delay = (np.array(x) for x in zip(*out, strict=True))
    return k, delay


@settings(max_examples=40, deadline=None)
@given(
    latency=st.floats(0.0, 0.3),
    jitter=st.floats(0.0, 0.2),
    rate=st.floats(5.0, 120.0),
    drop=st.floats(0.0, 0.5),
    seed=st.integers(0, 2**32 - 1),
)
def test_delivery_times_never_decrease(
    latency: float, jitter: float, rate: float, drop: float, seed: int
) -> None:
    spec = VideoLinkSpec(latency=latency, jitter=jitter, drop_prob=drop)
    k, delay = delays(spec, 300, seed, rate)
    assert np.all(delay >= 0.0)
    assert np.all(np.diff(k / rate + delay) >= -1e-12)


def test_mean_delay_is_latency_with_small_jitter() -> None:
    spec = VideoLinkSpec(latency=0.12, jitter=0.002)
    _, delay = delays(spec, 3000, seed=2)
    # jitter << frame interval (33 ms): nothing is raised, so the mean is the latency within 4.5 sd/sqrt(n).
    assert abs(delay.mean() - 0.12) < 4.5 * 0.002 / math.sqrt(len(delay))
    assert delay.std() == pytest.approx(0.002, rel=0.1)
    _, delay = delays(spec.model_copy(update={"jitter": 0.0}), 100, seed=2)
    assert np.all(delay == 0.12)


def test_large_jitter_is_clipped_and_raised() -> None:
    _, delay = delays(VideoLinkSpec(latency=0.01, jitter=0.1, **NO_LOSS), 2000, seed=4)
    assert delay.min() == 0.0  # clipped at zero
    assert np.all(np.diff(np.arange(2000) / RATE + delay) >= -1e-12)


def test_send_checks_its_input() -> None:
    vl = VideoLink(VideoLinkSpec(bitrate_kbps=None), (4, 4), (4, 4), RATE)
    with pytest.raises(RuntimeError, match="reset"):
        vl.send(np.zeros((4, 4, 3), np.uint8))
    vl.reset(np.random.default_rng(0))
    with pytest.raises(ValueError, match="uint8"):
        vl.send(np.zeros((4, 5, 3), np.uint8))
    with pytest.raises(ValueError, match="rate_hz"):
        VideoLink(VideoLinkSpec(), (4, 4), (4, 4), 0.0)


# ----------------------------------------------------------------------------------------- motion blur
K = np.array([[100.0, 0.0, 32.0], [0.0, 100.0, 32.0], [0.0, 0.0, 1.0]])


def edge(vertical: bool, channels: int = 1) -> np.ndarray:
    """64x64: 50 left of (or above) the middle, 200 beyond it."""
    img = np.full((64, 64, channels), 50, np.uint8)
    if vertical:
        img[:, 32:] = 200
    else:
        img[32:] = 200
    return img


def transition_width(profile: np.ndarray) -> int:
    """Pixels of a 50 -> 200 step profile strictly between its two levels."""
    return int(np.count_nonzero((profile > 51) & (profile < 199)))


def test_blur_below_half_pixel_is_identity() -> None:
    img = texture(0, (64, 64), 3)
    assert np.array_equal(motion_blur(img, np.zeros(3), K, 0.008), img)
    # 100 px * 0.5 rad/s * 8 ms = 0.4 px: below the threshold.
    assert np.array_equal(motion_blur(img, np.array([0.5, 0.0, 0.0]), K, 0.008), img)
    assert np.array_equal(motion_blur(img, np.array([3.0, 2.0, 0.0]), K, 0.0), img)
    # Roll about the optical axis is neglected.
    assert np.array_equal(motion_blur(img, np.array([0.0, 0.0, 50.0]), K, 0.008), img)


@pytest.mark.parametrize("length_px", [4.0, 10.0, 20.0])
def test_yaw_rate_blurs_vertical_edge_horizontally(length_px: float) -> None:
    omega_y = length_px / (K[0, 0] * 0.05)  # fx * omega_y * exposure = length
    out = motion_blur(edge(vertical=True), np.array([0.0, omega_y, 0.0]), K, 0.05)
    width = transition_width(out[32, :, 0])
    assert abs(width - length_px) <= 2, width  # a ramp of about the kernel's length
    assert np.all(out == out[:1])  # every row alike: no vertical spread
    # Motion along an edge leaves it as it was.
    along = motion_blur(edge(vertical=False), np.array([0.0, omega_y, 0.0]), K, 0.05)
    assert np.array_equal(along, edge(vertical=False))


def test_pitch_rate_blurs_horizontal_edge_vertically() -> None:
    out = motion_blur(edge(vertical=False, channels=3), np.array([2.0, 0.0, 0.0]), K, 0.05)  # 10 px
    assert out.shape == (64, 64, 3)
    assert abs(transition_width(out[:, 10, 0]) - 10) <= 2
    assert np.all(out == out[:, :1])  # every column alike


def test_blur_keeps_mean() -> None:
    # A flat margin wider than the kernel: the replicated border adds nothing, so only rounding remains.
    img = np.full((120, 160, 3), 90, np.uint8)
    img[20:100, 20:140] = texture(0, (120, 80), 3)
    out = motion_blur(img, np.array([1.0, -2.0, 0.0]), K, 0.05)  # (10, 5) px
    assert not np.array_equal(out, img)
    assert abs(out.astype(float).mean() - img.astype(float).mean()) < 0.05


@settings(max_examples=60, deadline=None)
@given(
    omega=st.tuples(*[st.floats(-20.0, 20.0)] * 3),
    exposure=st.floats(0.0, 0.1),
    channels=st.sampled_from([1, 3]),
    seed=st.integers(0, 2**32 - 1),
)
def test_blur_keeps_shape_dtype_and_range(omega, exposure: float, channels: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    lo, hi = sorted(rng.integers(0, 256, size=2))
    img = rng.integers(lo, hi + 1, size=(30, 40, channels)).astype(np.uint8)
    out = motion_blur(img, np.array(omega), np.array([[40.0, 0, 20], [0, 40.0, 15], [0, 0, 1]]), exposure)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert out.min() >= img.min() and out.max() <= img.max()


def test_send_can_decide_a_frames_fate_without_changing_the_others() -> None:
    """``lost=True`` / ``False`` overrides the loss model for that frame only: the model's stream is still
    drawn, so every other frame keeps the fate the seed gives it (the detector's dataset relies on it)."""
    spec = VideoLinkSpec(bitrate_kbps=None, drop_prob=0.3, burst_prob=0.0)
    frames = [texture(k, (160, 120)) for k in range(40)]
    free = stream(link(spec, render=(160, 120)), frames)
    dropped = next(k for k, o in enumerate(free) if o is None)
    kept = next(k for k, o in enumerate(free) if o is not None and k != dropped)
    vl = link(spec, render=(160, 120))
    forced = {dropped: False, kept: True}
    out = [vl.send(f, lost=forced.get(k)) for k, f in enumerate(frames)]
    assert out[dropped] is not None and out[kept] is None
    assert [o is None for k, o in enumerate(out) if k not in forced] == [
        o is None for k, o in enumerate(free) if k not in forced
    ]
