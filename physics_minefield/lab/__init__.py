"""The laboratory: experiments that put the agents of ``falcon_core`` on the minefield environments.

Configuration, factories, the trial loop, executors, results and resume, statistics,
recording, the studies (reproduction, ablation, noise sweep), the demo and the command line.
"""

from physics_minefield.lab.agents import agent_for

__all__ = ["agent_for"]
