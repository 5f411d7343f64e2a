"""Saving agents as ``.npz`` archives with a JSON header, loaded without pickle."""

from __future__ import annotations

import json
import os
import secrets
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

FORMAT = "falcon-agent"
FORMAT_VERSION = 1
_HEADER = "header"


class AgentFileError(ValueError):
    """A file that is not a readable agent archive of a version this package understands."""


def save_archive(path: str | os.PathLike, header: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``arrays`` and ``header`` to ``path`` atomically (a temporary file, then a rename)."""
    target = Path(path)
    if target.suffix != ".npz":
        raise ValueError(f"path={str(path)!r} is not allowed: expected a file name ending in .npz")
    full_header = {"format": FORMAT, "format_version": FORMAT_VERSION, **header}
    payload = {_HEADER: np.array(json.dumps(full_header))}
    payload.update(arrays)
    return atomic_write(target, lambda handle: np.savez(handle, **payload))


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], object]) -> Path:
    """Write a file through ``write(handle)`` into a temporary file beside it, then rename it into place.

    The temporary file is created with mode 0o666, so the umask gives it the permissions of
    any new file, and is fsync'ed before the rename (and the folder after it), so a crash or a
    power loss never leaves a partial file under the final name; on any error it is removed
    and ``path`` is left as it was.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        while True:
            tmp = target.parent / f".{target.name}.{secrets.token_hex(4)}.tmp"
            try:
                fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
                break
            except FileExistsError:
                continue
    except OSError as error:
        raise WriteError(target, error) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())  # the data is on disk before the name says the file is complete
        os.replace(tmp, target)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise WriteError(target, error) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _sync_folder(target.parent)
    return target


class WriteError(OSError):
    """A file that could not be written, named as the caller asked for it (not by its temporary name)."""

    def __init__(self, path: str | os.PathLike, cause: OSError) -> None:
        reason = cause.strerror or str(cause) or type(cause).__name__
        super().__init__(cause.errno, f"could not write {path}: {reason}")
        self.path = Path(path)

    def __str__(self) -> str:
        return str(self.strerror)


def _sync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (a no-op where folders cannot be opened, as on Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a folder; the rename itself is still atomic
    finally:
        os.close(fd)


def load_archive(path: str | os.PathLike, expected_class: str | None = None) -> tuple[dict, dict[str, np.ndarray]]:
    """Read an archive written by ``save_archive``, checking its format, version and (if given) class."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        raise AgentFileError(f"{path}: not an agent archive (a truncated, damaged or foreign file)") from None
    if _HEADER not in arrays:
        raise AgentFileError(f"{path}: no header found; this is not an agent saved by falcon_core")
    try:
        header = json.loads(str(arrays.pop(_HEADER)))
    except json.JSONDecodeError as error:
        raise AgentFileError(f"{path}: the header is not valid JSON ({error})") from None
    if header.get("format") != FORMAT:
        raise AgentFileError(f"{path}: format {header.get('format')!r}, expected {FORMAT!r}")
    version = header.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise AgentFileError(
            f"{path}: format version {version!r} is newer than this package reads ({FORMAT_VERSION}); "
            "upgrade the package"
        )
    if expected_class is not None and header.get("class") != expected_class:
        raise AgentFileError(f"{path}: holds a {header.get('class')!r}, expected a {expected_class!r}")
    return header, arrays


def stored_array(
    arrays: dict[str, np.ndarray],
    name: str,
    kind: str,
    shape: tuple[int | None, ...],
    low: float | None = None,
    high: float | None = None,
) -> np.ndarray:
    """The array ``name`` of an archive, checked as the agent that saved it would have written it: its kind ("f"
    floating point, "i" integer), its shape (None: any length) and its bounds; a damaged one raises AgentFileError."""
    if name not in arrays:
        raise AgentFileError(f"the array {name!r} is missing")
    array = arrays[name]
    if kind == "f" and array.dtype.kind in "biu":  # an agent writes real arrays as floats: these were rewritten
        raise AgentFileError(f"the array {name!r} holds {array.dtype} values, expected floating-point ones")
    kinds = "f" if kind == "f" else "iu"
    if array.dtype.kind not in kinds or array.ndim != len(shape):
        raise AgentFileError(f"the array {name!r} holds {array.dtype} values of {array.ndim} dimensions")
    if any(want is not None and got != want for got, want in zip(array.shape, shape)):
        expected = ", ".join("any" if want is None else str(want) for want in shape)
        raise AgentFileError(f"the array {name!r} has shape {array.shape}, expected ({expected})")
    if array.size and kind == "f" and not np.all(np.isfinite(array)):
        raise AgentFileError(f"the array {name!r} holds NaN or infinite values")
    if array.size and ((low is not None and array.min() < low) or (high is not None and array.max() > high)):
        raise AgentFileError(f"the array {name!r} has values outside [{low}, {high}]")
    return array


def read_agent(
    path: str | os.PathLike, build: Callable[[dict, dict[str, np.ndarray]], object], expected_class: str | None = None
) -> object:
    """The agent ``build(header, arrays)`` makes of the archive at ``path``; anything in the file that the
    agent refuses (a missing field, a bad value, arrays out of shape or range) is an AgentFileError naming it."""
    header, arrays = load_archive(path, expected_class)
    try:
        return build(header, arrays)
    except AgentFileError as error:
        raise AgentFileError(f"{path}: a damaged agent archive: {error}") from None
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as error:
        what = f"the header lacks {error}" if isinstance(error, KeyError) else f"{type(error).__name__}: {error}"
        raise AgentFileError(f"{path}: a damaged agent archive: {what}") from None
