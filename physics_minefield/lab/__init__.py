"""The laboratory: experiments that put the agents of ``falcon_core`` on the minefield environments.

Configuration, factories, the trial loop, executors, results and resume, statistics,
recording, the studies (reproduction, ablation, noise sweep), the demo and the command line.
"""
