"""Built-in dynamics plugins ``mlp`` and ``modular`` (the paper's models).

``options`` (typed options), ``networks`` (the MLP block stack and the single-joint
model), ``models`` (the :class:`~lookahead_cli.contracts.DynamicsModel` wrapper: deltas,
normalisers, files), ``training`` (Adam with early stopping), ``plugin`` (the factories
the entry points name). See ``docs/dynamics.md``.
"""
