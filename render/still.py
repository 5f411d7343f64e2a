"""Writing single frames as PNG images, atomically."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from render.errors import RenderError
from render.files import check_folder, publish, temporary_beside


def save_png(frame: np.ndarray, path: str | os.PathLike) -> Path:
    """Write an RGB ``uint8`` frame to ``path`` (a ``.png``) through a temporary file and a rename."""
    target = Path(path)
    if target.suffix.lower() != ".png":
        raise RenderError(f"path={str(path)!r} is not allowed: expected a file name ending in .png")
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
        raise RenderError(f"frame must be an (height, width, 3) uint8 RGB array, got {frame.shape} {frame.dtype}")
    ok, data = cv2.imencode(".png", np.ascontiguousarray(frame[..., ::-1]))
    if not ok:
        raise RuntimeError("OpenCV could not encode the PNG")
    check_folder(target)
    tmp = temporary_beside(target, ".png")
    try:
        with open(tmp, "wb") as handle:
            handle.write(data.tobytes())
            handle.flush()
            os.fsync(handle.fileno())
        return publish(tmp, target)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise RenderError(f"could not write {target}: {error.strerror or error}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
