"""The study's stages as library functions: typed config in, a report out.

* :mod:`.train`: ``train_policy`` (a PPO policy and value function);
* :mod:`.collect`: ``collect`` and ``merge_shards`` (a transition dataset);
* :mod:`.fit`: ``fit_dynamics`` (a dynamics model and its error table);
* :mod:`.evaluate`: ``plan_eval`` (PPO against PPO-MPC, one cell of the evaluation);
* :mod:`.sweep`: ``generalize`` and ``cost`` (many cells of the same evaluation);
* :mod:`.base`: :class:`~.base.Layers` (where a config comes from),
  :class:`~.base.StageReport`, and the run directory's start and finish.

Each function resolves its config from :class:`~.base.Layers` (the only place it is
built), runs, writes its run directory and returns a :class:`~.base.StageReport`. The
commands (:mod:`lookahead_cli.commands`) and the study (:mod:`lookahead_cli.reproduce`)
call these functions; nothing here imports either of them, or typer.
"""
