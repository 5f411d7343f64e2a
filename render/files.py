"""Writing output files so that a failure leaves nothing half-written behind."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def temporary_beside(target: Path, suffix: str) -> Path:
    """A new empty temporary file in ``target``'s folder, to be published or removed."""
    fd, tmp = tempfile.mkstemp(
        dir=target.parent if str(target.parent) else ".", prefix=f".{target.stem}.", suffix=suffix
    )
    os.close(fd)
    return Path(tmp)


def publish(tmp: Path, target: Path) -> Path:
    """Give ``tmp`` the permissions a new file gets here (umask), then rename it onto ``target``."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, target)
    return target
