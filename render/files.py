"""Writing output files so that a failure leaves nothing half-written behind."""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from render.errors import RenderError


def check_folder(path: Path) -> None:
    """Refuse a target whose folder does not exist or cannot be written (folders are not created)."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise RenderError(f"path={str(path)!r}: folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise RenderError(f"path={str(path)!r}: folder {str(parent)!r} is not writable")


def temporary_beside(target: Path, suffix: str) -> Path:
    """A new empty file in ``target``'s folder, to be published or removed.

    It is created with mode 0o666 so that the process umask gives it the permissions of any
    new file (reading the umask would change it for a moment, which other threads would see).
    """
    folder = target.parent if str(target.parent) else Path(".")
    while True:
        tmp = folder / f".{target.stem}.{secrets.token_hex(4)}{suffix}"
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
        except FileExistsError:
            continue
        except OSError as error:
            raise RenderError(f"could not write {target}: {error.strerror or error}") from None
        return tmp


def publish(tmp: Path, target: Path) -> Path:
    """Rename the finished temporary file onto ``target`` (atomic on one file system)."""
    os.replace(tmp, target)
    return target
