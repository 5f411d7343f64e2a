"""What the falcon_core tests build agents with: the backends to run, a minefield-sized discrete agent, one grown to
a number of nodes, and a network set node by node."""

import numpy as np

from falcon_core import TDFalcon, backend

#: the backends this build runs: NumPy always, the compiled kernel where it is built
BACKENDS = ["numpy"] + (["compiled"] if backend() == "compiled" else [])
STATE = np.full(13, 0.5)  # a state of the minefield's size


def discrete() -> TDFalcon:
    """A discrete agent over a 13-value state and 5 actions (the minefield's sizes), seed 0."""
    return TDFalcon(13, n_actions=5, seed=0)


def growing_agent(backend_name: str, nodes: int) -> TDFalcon:
    """An agent with ``nodes`` committed nodes, one per distinct state (state vigilance 1)."""
    agent = TDFalcon(
        1, n_actions=1, seed=0, preset="paper", complement_state="all", rho=(1.0, 0.0, 0.0), backend=backend_name
    )
    for i in range(nodes):
        agent.learn([i / 1000], 0, 0.0, [i / 1000], True)
    assert agent.n_nodes == nodes
    return agent


def network(agent: TDFalcon, nodes: list[tuple[list[float], int, float]]) -> None:
    """Set committed nodes (coded state weights, action, Q) and the uncommitted node."""
    dim = agent.art.channels[0].field_dim
    w1 = np.array([n[0] for n in nodes] + [[1.0] * dim])
    w2 = np.array([np.eye(agent.n_actions)[n[1]] for n in nodes] + [[1.0] * agent.n_actions])
    w3 = np.array([[n[2], 1.0 - n[2]] for n in nodes] + [[1.0, 1.0]])
    agent.art.set_weights([w1, w2, w3])
