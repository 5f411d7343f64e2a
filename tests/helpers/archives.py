"""Saved agents damaged on purpose, as a user may receive them: the tests of the loaders share this."""

import json

import numpy as np


def rewrite(source, target, header=None, arrays=None):
    """Copy an agent archive with its header or arrays changed (a damaged file as a user may receive one)."""
    with np.load(source, allow_pickle=False) as data:
        content = {name: data[name] for name in data.files}
    meta = json.loads(str(content["header"]))
    if header:
        header(meta)
    if arrays:
        arrays(content)
    content["header"] = np.array(json.dumps(meta))
    np.savez(target, **content)
    return target
