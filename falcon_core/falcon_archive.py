"""A TD-FALCON agent's archive: what ``TDFalcon.save`` writes (a JSON header and NumPy arrays) and the agent read back
from it, checked array by array."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from falcon_core.errors import check_int
from falcon_core.io import AgentFileError, stored_array
from falcon_core.parameters import upgrade_parameters

if TYPE_CHECKING:
    from falcon_core.td_falcon import TDFalcon

MARKS = ("wins", "held", "released", "inserted_nodes")  # the per-node arrays of an archive beside the weights


def archive_of(agent: TDFalcon) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and the arrays of ``agent``: its parameters, network, random state, schedule and context."""
    header = {
        "class": "TDFalcon",
        "state_dim": agent.state_dim,
        "n_actions": agent.n_actions,
        "action_dim": agent.action_dim,
        "selection": agent.selection,
        "seed": agent.seed,
        "preset": agent.preset,
        "parameters": agent.params.to_dict(),
        "rng_state": agent.rng.bit_generator.state,
        "trial": agent.exploration.trial,
        "context": agent.context,
    }
    art = agent.art
    arrays = {f"w{k}": np.array(art.weights(k)) for k in range(3)}
    arrays["wins"] = agent.wins
    arrays["held"] = np.flatnonzero(art.held)
    arrays["released"] = np.flatnonzero(art.given & ~art.held)
    inserted = agent._inserted
    arrays["inserted_nodes"] = np.array(list(inserted), dtype=np.int64)
    for k in range(3):
        width = art.channels[k].field_dim
        arrays[f"inserted_w{k}"] = np.array([w[k] for w in inserted.values()]).reshape(-1, width)
    return header, arrays


def agent_of(cls: type[TDFalcon], header: dict, arrays: dict[str, np.ndarray]) -> TDFalcon:
    """The agent an archive's header and arrays hold; an array of the wrong kind, shape or range is refused."""
    params = upgrade_parameters(header["parameters"])
    agent = cls(
        header["state_dim"],
        n_actions=header["n_actions"],
        action_dim=header["action_dim"],
        selection=header["selection"],
        seed=header["seed"],
        preset=header["preset"],
        **params,
    )
    widths = [channel.field_dim for channel in agent.art.channels]
    weights = [stored_array(arrays, f"w{k}", "f", (None, widths[k]), 0.0, 1.0) for k in range(3)]
    rows = {w.shape[0] for w in weights}
    if len(rows) != 1 or min(rows) < 1:
        raise AgentFileError(f"the weight arrays have {sorted(rows)} rows, expected one count >= 1 for all three")
    n = rows.pop() - 1
    empty = {"wins": np.zeros(n, dtype=np.int64)}  # 0.1 kept no counts; the rest is kept since version 0.3
    marks = {name: arrays.get(name, empty.get(name, np.zeros(0, dtype=np.int64))) for name in MARKS}
    wins = stored_array(marks, "wins", "i", (n,), 0)
    held, released, inserted = (stored_array(marks, name, "i", (None,), 0, n - 1) for name in MARKS[1:])
    agent.art.set_weights(weights, wins=wins)
    agent.art.hold(held)
    agent.art.release(released)
    given = {f"inserted_w{k}": arrays.get(f"inserted_w{k}", np.zeros((0, widths[k]))) for k in range(3)}
    rows_in = [stored_array(given, f"inserted_w{k}", "f", (inserted.size, widths[k]), 0.0, 1.0) for k in range(3)]
    agent._inserted = {int(node): [rows_in[k][i] for k in range(3)] for i, node in enumerate(inserted)}
    agent.rng.bit_generator.state = header["rng_state"]
    agent.exploration.trial = check_int("trial", header["trial"], 0)
    agent.context = dict(header.get("context") or {})
    return agent
