"""The study's stages as library functions: a typed config in, a report out.

* :mod:`.train`: ``train_policy(cfg)`` (a PPO policy and value function);
* :mod:`.collect`: ``collect(cfg)`` and ``merge_shards(cfg, shards)`` (a dataset);
* :mod:`.fit`: ``fit_dynamics(cfg)`` (a dynamics model and its error table);
* :mod:`.plan_eval`: ``plan_eval(cfg)`` (PPO against PPO-MPC, one cell of the evaluation);
* :mod:`.sweep`: ``generalize(cfg)`` and ``cost(cfg)`` (many cells of the same evaluation);
* :mod:`.learn`: ``learn_benchmark(layers)`` (checkpoints of training runs);
* :mod:`.base`: :class:`~.base.Layers` (where a config comes from),
  :class:`~.base.StageReport`, and the run directory's start and finish.

Each stage module has a ``resolve`` function (``resolve_generalize``, ``resolve_cost``
in :mod:`.sweep`) that builds its config from :class:`~.base.Layers` (defaults,
``--config`` files, ``--set``, flags), and the stage function takes that config, as one
built in Python would be: it loads the plugins, lays a trained run's settings under the
user's where the stage reads one, runs, writes its run directory and returns a
:class:`~.base.StageReport`. The commands (:mod:`lookahead_cli.commands`) and the study
(:mod:`lookahead_cli.reproduce`) call ``stage(resolve(layers))``; nothing here imports
either of them, or typer.
"""
