"""Streaming video files, chosen by extension: H.264 ``.mp4``, VP8 ``.webm`` and MJPG ``.avi``, encoded by the
ffmpeg that imageio-ffmpeg ships.

Frames are written one at a time, so memory stays flat however long the video. The file is
written under a temporary name and renamed when closed: an error leaves no half-written file.
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType

import numpy as np

from render.errors import RenderError
from render.files import check_folder, publish, temporary_beside

FORMATS = {".mp4": "H.264", ".webm": "VP8", ".avi": "MJPG"}
#: ffmpeg's encoder, output pixel format and options for each format (fast settings: videos are written often)
ENCODERS = {
    ".mp4": ("libx264", "yuv420p", ("-preset", "veryfast", "-crf", "20")),
    ".webm": ("libvpx", "yuv420p", ("-deadline", "realtime", "-cpu-used", "8", "-b:v", "4M", "-crf", "10")),
    ".avi": ("mjpeg", "yuvj420p", ("-q:v", "3")),
}


class VideoWriter:
    """Write RGB ``uint8`` frames of one fixed size to a video file; use as a context manager."""

    def __init__(self, path: str | os.PathLike, fps: float = 30.0, size: tuple[int, int] | None = None) -> None:
        self.path = Path(path)
        self.suffix = self.path.suffix.lower()
        if self.suffix not in FORMATS:
            raise RenderError(
                f"path={str(path)!r}: extension {self.path.suffix or '(none)'!r} is not allowed: expected one of "
                + ", ".join(f"{k} ({v})" for k, v in FORMATS.items())
            )
        if not (isinstance(fps, (int, float)) and 0 < fps <= 240):
            raise RenderError(f"fps={fps!r} is not allowed: expected a number in (0, 240]")
        if size is not None:
            _check_size(size)
        check_folder(self.path)
        with deferred_stops():  # a file can be made there (refused now, not after the frames were drawn)
            temporary_beside(self.path, self.suffix).unlink()
        self._tmp: Path | None = None  # the partial file, made with the first frame
        self.fps = float(fps)
        self.size = size  # (width, height), fixed by the first frame when None
        self.frames = 0
        self._sink = None

    def _open(self, width: int, height: int) -> None:
        import imageio_ffmpeg

        codec, pix_fmt, params = ENCODERS[self.suffix]
        with deferred_stops():  # the file, the encoder process and the generator that stops it: all or none
            self._tmp = temporary_beside(self.path, self.suffix)
            self._start(imageio_ffmpeg, width, height, codec, pix_fmt, params)

    def _start(self, imageio_ffmpeg: object, width: int, height: int, codec: str, pix_fmt: str, params: tuple) -> None:
        self._sink = imageio_ffmpeg.write_frames(  # type: ignore[attr-defined]
            str(self._tmp),
            (width, height),
            fps=self.fps,
            codec=codec,
            pix_fmt_in="rgb24",
            pix_fmt_out=pix_fmt,
            quality=None,
            bitrate=None,
            output_params=list(params),
            macro_block_size=2,
            ffmpeg_log_level="quiet",  # a failure is reported once, by this writer
        )
        self._sink.send(None)

    def write(self, frame: np.ndarray) -> None:
        """Append one ``(height, width, 3)`` RGB ``uint8`` frame."""
        if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise RenderError(
                f"frame must be an (height, width, 3) uint8 RGB array, got "
                f"{getattr(frame, 'shape', None)} {getattr(frame, 'dtype', type(frame).__name__)}"
            )
        height, width = frame.shape[:2]
        if self.size is None:
            _check_size((width, height))
            self.size = (width, height)
        if (width, height) != tuple(self.size):
            raise RenderError(f"frame is {width}x{height}, expected {self.size[0]}x{self.size[1]} like the others")
        try:
            if self._sink is None:
                self._open(width, height)
            with deferred_stops():  # a stop lands here, never inside the encoder's generator (which would kill
                self._sink.send(np.ascontiguousarray(frame))  # ffmpeg without waiting, racing the file's removal)
        except (OSError, RuntimeError) as error:
            reason = self._named(error)  # before the partial file goes: a full disk is seen while it is full
            self.abort()
            raise RenderError(f"could not write {self.path}: {reason}") from None
        self.frames += 1

    def _named(self, error: BaseException) -> str:
        """An encoder's failure in one line, its temporary file named as the file the caller asked for."""
        reason = _full_disk(self._tmp)
        if reason:
            return reason
        lines = [line.strip() for line in str(error).replace(str(self._tmp), str(self.path)).splitlines()]
        known = [line for line in lines if any(word in line for word in _CAUSES)]
        told = [line for line in lines if line and not line.endswith(":")]  # not a header such as "STDERR OUTPUT:"
        return (known or told or [type(error).__name__])[-1]

    def close(self) -> Path:
        """Finish the file and move it into place; returns its path."""
        if self._sink is None:
            self.abort()
            raise RenderError(f"no frames were written: {self.path} was not created")
        try:
            self._sink.close()
        except (OSError, RuntimeError) as error:
            self._sink = None
            reason = self._named(error)
            self.abort()
            raise RenderError(f"could not finish {self.path}: {reason}") from None
        self._sink = None
        # ffmpeg can fail at its trailer without an error the pipe sees: count what reached the file
        found = _frames_in(self._tmp)
        if found != self.frames:
            reason = _full_disk(self._tmp) or "the encoder's writes did not all reach the file"
            self.abort()
            raise RenderError(f"could not write {self.path}: {reason} ({found} of {self.frames} frames written)")
        try:
            with open(self._tmp, "rb") as handle:
                os.fsync(handle.fileno())
            return publish(self._tmp, self.path)
        except OSError as error:
            self.abort()
            raise RenderError(f"could not write {self.path}: {error.strerror or error}") from None

    def abort(self) -> None:
        """Stop writing and remove the partial file."""
        if self._sink is not None:
            quiet = logging.getLogger("imageio_ffmpeg")  # its "no frames have been written" is ours to say
            was, quiet.disabled = quiet.disabled, True
            try:
                self._sink.close()
            except (OSError, RuntimeError, ValueError):  # the encoder may already be broken; the file goes anyway
                pass
            finally:
                quiet.disabled = was
            self._sink = None
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()


@contextmanager
def deferred_stops() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for a moment: a stop that arrives while a file and the encoder that writes
    it are being made (or a frame is being handed over) takes effect just after, when both are known, so that
    the stop's clean-up removes both. Its handler then runs as it would have (in the main thread only; a
    signal mask would not do, as a process's signal may be delivered to any of its threads)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[tuple[int, object]] = []
    previous = {number: signal.signal(number, lambda n, f: held.append((n, f))) for number in _STOPS}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        if held:
            number, frame = held[0]
            handler = previous[number]
            if callable(handler):
                handler(number, frame)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), number)


_STOPS = (signal.SIGINT, signal.SIGTERM)
_CAUSES = ("No space left", "Permission denied", "Read-only file system", "File too large", "Disk quota")


def _full_disk(path: Path) -> str:
    """'no space left on device' when the file system holding ``path`` is full, else ''."""
    try:
        return "no space left on device" if shutil.disk_usage(path.parent or ".").free == 0 else ""
    except OSError:
        return ""


def _frames_in(path: Path) -> int:
    """How many frames OpenCV can read back from a video file (0 when it cannot open it)."""
    import cv2

    capture = cv2.VideoCapture(str(path))
    count = 0
    try:
        while capture.isOpened() and capture.grab():
            count += 1
    finally:
        capture.release()
    return count


MAX_SIDE = 8192  # pixels: the largest frame side (a tiled video of several 4096-pixel episodes fits)


def _check_size(size: tuple[int, int]) -> None:
    width, height = size
    if not (16 <= width <= MAX_SIDE and 16 <= height <= MAX_SIDE) or width % 2 or height % 2:
        raise RenderError(
            f"frame size {width}x{height} is not allowed: expected even width and height in [16, {MAX_SIDE}]"
        )


def tile(frames: list[np.ndarray], rows: int, cols: int) -> np.ndarray:
    """Put up to rows x cols frames of one size side by side (blank where there are fewer)."""
    height, width = frames[0].shape[:2]
    out = np.zeros((rows * height, cols * width, 3), dtype=np.uint8)
    for index, frame in enumerate(frames[: rows * cols]):
        r, c = divmod(index, cols)
        out[r * height : (r + 1) * height, c * width : (c + 1) * width] = frame
    return out
