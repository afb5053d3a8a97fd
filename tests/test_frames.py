import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

from tifluid.core.errors import BadInput
from tifluid.io.frames import FrameWriter, frame_path, read_png


def frames(n, h=300, w=300):
    """Smooth, distinct frames (a moving gradient), so a lossy codec keeps them recognisable."""
    y, x = np.mgrid[:h, :w]
    return [np.stack([(x + 20 * i) % 256, (y + 10 * i) % 256, np.full_like(x, 40 * i % 256)], axis=2)
            .astype(np.uint8) for i in range(n)]


def leftovers(root):
    return [p for p in root.rglob("*") if p.name.startswith(".") or ".tmp" in p.name]


def test_frame_path_is_zero_padded(tmp_path):
    assert frame_path(tmp_path, 7) == tmp_path / "frames" / "frame_00007.png"
    assert frame_path(tmp_path, 12345).name == "frame_12345.png"


def test_pngs_and_mp4(tmp_path):
    images = frames(5)
    with FrameWriter(tmp_path, fps=10) as w:
        for step, img in zip(range(0, 50, 10), images):
            w.add(step, img)
    names = sorted(p.name for p in (tmp_path / "frames").iterdir())
    assert names == [f"frame_{s:05d}.png" for s in range(0, 50, 10)]
    for step, img in zip(range(0, 50, 10), images):
        assert np.array_equal(iio.imread(frame_path(tmp_path, step)), img)
    video = iio2.mimread(tmp_path / "video.mp4", format="FFMPEG")
    assert len(video) == 5
    assert all(frame.shape == (300, 300, 3) for frame in video)
    for got, want in zip(video, images):   # lossy, but clearly the same pictures, in order
        assert np.abs(got.astype(int) - want).mean() < 8
    assert leftovers(tmp_path) == []


def test_odd_size_is_padded_not_resized(tmp_path):
    with FrameWriter(tmp_path, frames=False, gif=True) as w:
        for i, img in enumerate(frames(3, h=31, w=45)):
            w.add(i, img)
    assert not (tmp_path / "frames").exists()
    video = iio2.mimread(tmp_path / "video.mp4", format="FFMPEG")
    assert len(video) == 3 and video[0].shape == (32, 46, 3)
    gif = iio.imread(tmp_path / "video.gif", index=None)
    assert gif.shape[0] == 3 and gif.shape[1:3] == (32, 46)
    assert leftovers(tmp_path) == []


def test_exception_inside_with_still_finishes(tmp_path):
    images = frames(3, 64, 64)
    with pytest.raises(RuntimeError, match="boom"):
        with FrameWriter(tmp_path, fps=5) as w:
            for i, img in enumerate(images):
                w.add(i, img)
            raise RuntimeError("boom")
    assert len(list((tmp_path / "frames").iterdir())) == 3
    assert len(iio2.mimread(tmp_path / "video.mp4", format="FFMPEG")) == 3
    assert leftovers(tmp_path) == []


def test_caller_may_reuse_its_buffer(tmp_path):
    img = np.zeros((16, 16, 3), np.uint8)
    with FrameWriter(tmp_path, video=False) as w:
        for i in range(4):
            img[:] = 50 * i
            w.add(i, img)
    for i in range(4):
        assert iio.imread(frame_path(tmp_path, i)).max() == 50 * i


def test_many_frames_bounded_queue(tmp_path):
    with FrameWriter(tmp_path, video=False, workers=1, queue_size=2) as w:
        for i in range(30):
            w.add(i, np.full((8, 8, 3), i, np.uint8))
    assert len(list((tmp_path / "frames").iterdir())) == 30


def test_no_frames_no_video(tmp_path):
    with FrameWriter(tmp_path):
        pass
    assert not (tmp_path / "video.mp4").exists()
    assert leftovers(tmp_path) == []


def test_bad_input(tmp_path):
    with pytest.raises(BadInput, match="fps"):
        FrameWriter(tmp_path, fps=0)
    with FrameWriter(tmp_path, video=False) as w:
        with pytest.raises(BadInput, match="image"):
            w.add(0, np.zeros((8, 8), np.uint8))
        with pytest.raises(BadInput, match="uint8"):
            w.add(0, np.zeros((8, 8, 3), np.float32))
        w.add(0, np.zeros((8, 8, 3), np.uint8))
        with pytest.raises(BadInput, match="shape"):
            w.add(1, np.zeros((8, 10, 3), np.uint8))
    with pytest.raises(BadInput, match="close"):
        w.add(2, np.zeros((8, 8, 3), np.uint8))


def test_write_errors_surface(tmp_path):
    blocker = tmp_path / "frames"
    blocker.write_text("not a folder")
    with pytest.raises(OSError):
        with FrameWriter(tmp_path, video=False) as w:
            w.add(0, np.zeros((8, 8, 3), np.uint8))


def test_resume_feeds_the_video_from_pngs_on_disk(tmp_path):
    images = frames(4, 32, 32)
    with FrameWriter(tmp_path, video=False) as w:
        for i, img in enumerate(images[:2]):
            w.add(i, img)
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "frames").iterdir()}
    with FrameWriter(tmp_path, fps=5) as w:
        for i in range(2):
            w.add(i, read_png(frame_path(tmp_path, i)), png=False)
        for i, img in enumerate(images[2:], start=2):
            w.add(i, img)
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "frames").iterdir() if p.name in before} == before
    assert len(list((tmp_path / "frames").iterdir())) == 4
    assert np.array_equal(read_png(frame_path(tmp_path, 3)), images[3])
    assert len(iio2.mimread(tmp_path / "video.mp4", format="FFMPEG")) == 4
    with pytest.raises(BadInput):
        read_png(tmp_path / "missing.png")


def test_encode_png_round_trips_through_an_independent_decoder():
    import imageio.v3 as iio

    from tifluid.io.frames import encode_png

    rng = np.random.default_rng(3)
    for image in (rng.integers(0, 256, (37, 53, 3), dtype=np.uint8),            # noise: every byte wraps
                  np.tile(np.arange(256, dtype=np.uint8)[:, None, None], (1, 5, 3)),  # a vertical ramp
                  np.zeros((1, 1, 3), np.uint8)):
        assert np.array_equal(iio.imread(encode_png(image), extension=".png"), image)
