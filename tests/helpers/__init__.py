"""What several test files share: import as ``helpers.commands``, ``helpers.record_trajectory``, and for falcon_core
``helpers.agents``, ``helpers.archives``, ``helpers.fuzz``, ``helpers.lockstep``.

``tests/`` is on ``sys.path`` (``pythonpath = ["tests"]`` in ``pyproject.toml``'s pytest table,
and ``tests/conftest.py``), so ``helpers`` is found however pytest is started.
"""
