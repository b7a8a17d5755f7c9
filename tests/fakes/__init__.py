"""The test fakes: one set, registered one way.

* :mod:`.point`: the point world (task, exact dynamics model, linear Gaussian policy,
  simulator whose physics follows object, density and size) and the run directories
  made from it; plugins ``point``, ``point-policy``, ``point-model``.
* :mod:`.linear`: a simulator stepping a known linear system and a tiny policy, for the
  dataset and fitting tests; plugins ``fakelin``, ``fakepol``.
* :mod:`.runner_envs`: environments on the point task for the training loop's tests.

The plugins are the entry points of one test-only distribution that the
``fake_plugins`` fixture of ``tests/conftest.py`` puts on ``sys.path``.
"""
