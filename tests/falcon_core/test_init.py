"""The package's namespace (falcon_core/__init__.py): its star import and ``load_agent``, which reads either
agent class. Each test failed before its fix."""

import falcon_core
from falcon_core import BPQLearner, TDFalcon, load_agent


def test_star_import_works():
    namespace: dict = {}
    exec("from falcon_core import *", namespace)
    assert all(name in namespace for name in falcon_core.__all__)


def test_load_agent_reads_either_class(tmp_path):
    TDFalcon(3, n_actions=2, seed=0).save(tmp_path / "a.npz")
    BPQLearner(3, 2, seed=0).save(tmp_path / "b.npz")
    assert isinstance(load_agent(tmp_path / "a.npz"), TDFalcon)
    assert isinstance(load_agent(tmp_path / "b.npz"), BPQLearner)
