"""The training loop: rollouts, updates, logging, checkpoints and resume.

The runner owns time and I/O; :mod:`.algorithm` owns the maths and :mod:`.storage`
the memory layout. Checkpoints live in ``<run>/checkpoints/``: ``step_<N>`` every
``save_every`` iterations (the newest ``keep_checkpoints`` kept), ``last`` every
``save_last_every`` iterations and whenever training stops, ``best`` when the mean
episode return of the last ``games_to_track`` episodes improves.
"""

from __future__ import annotations

import math
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lookahead_cli.contracts import CurriculumEnv, TrainContext, VectorEnv
from lookahead_cli.episode_stats import EpisodeStats
from lookahead_cli.errors import UserError

from . import checkpoint as ckpt
from .algorithm import PPO, NonFiniteLoss
from .config import PPOOptions
from .demos import DemoSet, cloning_weight, pretrain
from .modules import ActorCritic
from .storage import RolloutStorage

#: Multiplier that gives each resumed session its own environment seed.
_RESEED = 100_003


class _StepLog:
    """One whole step of every copy, filled group by group, for the transition sink."""

    def __init__(self, n: int, state_size: int, goal_size: int, action_size: int) -> None:
        self.state = np.zeros((n, state_size), dtype=np.float32)
        self.goal = np.zeros((n, goal_size), dtype=np.float32)
        self.action = np.zeros((n, action_size), dtype=np.float32)
        self.next_state = np.zeros((n, state_size), dtype=np.float32)
        self.reward = np.zeros(n, dtype=np.float32)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)

    def before(self, rows: np.ndarray, state: np.ndarray, goal: np.ndarray,
               action: np.ndarray) -> None:
        self.state[rows] = state[rows]
        self.goal[rows] = goal[rows]
        self.action[rows] = action

    def after(self, rows: np.ndarray, next_state: np.ndarray, reward: np.ndarray,
              terminated: np.ndarray, truncated: np.ndarray) -> None:
        self.next_state[rows] = next_state
        self.reward[rows] = reward
        self.terminated[rows] = terminated
        self.truncated[rows] = truncated

    def write(self, sink: Any) -> None:
        sink(self.state, self.action, self.next_state, self.goal, self.reward,
             self.terminated, self.truncated)


class OnPolicyRunner:
    """Trains a :class:`ActorCritic` with :class:`PPO` on a vectorized environment.

    Args:
        env: the environment (the caller closes it).
        options: the plugin options.
        ctx: the core's training context.
    """

    def __init__(self, env: VectorEnv, options: PPOOptions, ctx: TrainContext) -> None:
        self.env = env
        self.opt = options
        self.ctx = ctx
        self.device = torch.device(ctx.device)
        self.task = env.task
        self.model = ActorCritic(self.task.obs_size, self.task.action_size, options)
        self.model.to(self.device)
        self.generator = torch.Generator().manual_seed(int(ctx.seed))
        self.ppo = PPO(self.model, options, self.generator)
        self.storage = RolloutStorage(options.horizon_length, env.num_envs,
                                      self.task.obs_size, self.task.action_size, self.device)
        self.episodes = EpisodeStats(options.games_to_track)
        self.step = 0
        self.iteration = 0
        self.best_score = -math.inf
        self.ckpt_dir = Path(ctx.run_dir) / "checkpoints"
        self.last_saved: tuple[Path, int] | None = None
        self.sim_seconds = 0.0
        # per group of copies: how to index its rows in numpy and in torch (row_groups)
        self.groups: list[tuple[Any, Any]] = []
        self.demos = (DemoSet(ctx.demonstrations, self.task, self.device)
                      if ctx.demonstrations is not None else None)

    # -- helpers ------------------------------------------------------------------------

    def _observe(self, state: np.ndarray, goal: np.ndarray) -> torch.Tensor:
        s = torch.as_tensor(state, dtype=torch.float32, device=self.device)
        g = torch.as_tensor(goal, dtype=torch.float32, device=self.device)
        return self.task.observe(s, g)

    def _trainer_state(self) -> dict[str, Any]:
        return {"step": self.step, "iteration": self.iteration, "learning_rate": self.ppo.lr,
                "best_score": self.best_score if math.isfinite(self.best_score) else None,
                "seed": int(self.ctx.seed), "episodes": self.episodes.to_json(),
                "num_envs": self.env.num_envs, "curriculum": self._curriculum_state()}

    def _curriculum_state(self) -> dict[str, Any]:
        return self.env.curriculum_state() if isinstance(self.env, CurriculumEnv) else {}

    def save_checkpoint(self, name: str) -> Path:
        """Write checkpoint ``name`` under ``<run>/checkpoints``."""
        files = ckpt.checkpoint_files(self.model, self.opt, self.ppo.optimizer,
                                      self.generator, self._trainer_state())
        path = ckpt.write_directory(self.ckpt_dir / name, files)
        if name == "last":
            self.last_saved = (path, self.step)
        return path

    def _prune(self) -> None:
        numbered = sorted(self.ckpt_dir.glob("step_*"))
        for old in numbered[: max(0, len(numbered) - self.opt.keep_checkpoints)]:
            shutil.rmtree(old, ignore_errors=True)

    def load_checkpoint(self, directory: Path) -> None:
        """Continue from a checkpoint: weights, normalisers, Adam, schedule, RNG, counters.

        Raises:
            UserError: not a checkpoint, or one whose network differs from the options.
        """
        model, options, _meta = ckpt.read_policy(directory, self.device)
        if options.model_dump() != self.opt.model_dump():
            raise UserError(f"--resume: the ppo options in {directory} differ from this "
                            "run's policy options; resume with the run's own config")
        self.model.load_state_dict(model.state_dict())
        tensors, trainer = ckpt.read_trainer(directory)
        ckpt.restore_optimizer(self.ppo.optimizer, tensors, trainer["optimizer"])
        self.ppo.set_lr(float(trainer["learning_rate"]))
        self.generator.set_state(tensors["rng.generator"])
        torch.set_rng_state(tensors["rng.torch"])
        self.step = int(trainer["step"])
        self.iteration = int(trainer["iteration"])
        best = trainer.get("best_score")
        self.best_score = float(best) if best is not None else -math.inf
        self.episodes.load_json(trainer.get("episodes", {}))
        if isinstance(self.env, CurriculumEnv):
            try:
                self.env.load_curriculum_state(trainer.get("curriculum") or {})
            except ValueError as err:  # a checkpoint beside another run's config
                raise UserError(f"{directory}: {err}; the run's config.yaml names a "
                                "different curriculum") from err
        self.last_saved = (Path(directory), self.step)

    def warm_start(self, directory: Path) -> None:
        """Start from another policy's networks and normalisers (weights only: the
        optimiser, learning rate, RNG and counters stay this run's).

        Raises:
            UserError: not a ppo policy directory, or one whose networks have other
                parameters or shapes than this run's.
        """
        source, _options, _meta = ckpt.read_policy(directory, self.device)
        mine, theirs = self.model.state_dict(), source.state_dict()
        differ = sorted(k for k in mine.keys() | theirs.keys()
                        if k not in mine or k not in theirs or mine[k].shape != theirs[k].shape)
        if differ:
            raise UserError(f"init_from: the networks in {directory} differ from this run's "
                            f"({', '.join(differ[:3])}{', ...' if len(differ) > 3 else ''}); "
                            "give this run the same policy.options network sizes")
        self.model.load_state_dict(theirs)

    def _diverged(self, exc: NonFiniteLoss) -> UserError:
        if self.last_saved is not None:
            keep = f"the last good checkpoint is {self.last_saved[0]} (step {self.last_saved[1]})"
        else:
            keep = "no checkpoint had been saved yet"
        return UserError(
            f"training stopped: {exc} in the PPO update at step {self.step} "
            f"(iteration {self.iteration + 1}); {keep}; try a lower "
            "policy.options.learning_rate or max_lr, or check the simulator's states"
        )

    # -- the loop -----------------------------------------------------------------------

    def learn(self) -> str:
        """Train until ``ctx.total_steps``; returns ``"finished"`` or ``"stopped"``.

        Raises:
            UserError: a non-finite loss (the last good checkpoint is kept).
        """
        ctx, opt, env, model = self.ctx, self.opt, self.env, self.model
        fresh = ctx.resume_from is None
        if not fresh:
            self.load_checkpoint(Path(ctx.resume_from))
        elif ctx.init_from is not None:
            self.warm_start(Path(ctx.init_from))
        state, goal = env.reset(seed=int(ctx.seed) + _RESEED * self.iteration)
        obs = self._observe(state, goal)
        if opt.normalize_input and fresh and ctx.init_from is None:
            model.obs_norm.update(obs)
        if ctx.resume_from is None and self.demos is not None and opt.bc_pretrain_epochs > 0:
            ctx.log(0, {**pretrain(model, self.demos, opt, self.generator),
                        "demonstrations": float(len(self.demos))})
        self.groups = [self._selector(np.asarray(g, dtype=np.int64))
                       for g in env.row_groups(opt.step_groups)]
        per_iter = opt.horizon_length * env.num_envs
        t0, step0 = time.perf_counter(), self.step
        while self.step < ctx.total_steps:
            self.storage.clear()
            try:
                with torch.no_grad():
                    collected = self._collect(state, goal, obs)
            except Exception:
                if not ctx.should_stop():
                    raise
                collected = None  # Ctrl-C reached the simulator's workers too
            if collected is None:  # keep what was learned
                self.save_checkpoint("last")
                return "stopped"
            state, goal, obs, seen = collected
            last_values = self.ppo.value(model.normalize_obs(obs))
            self.storage.compute_returns(last_values, opt.gamma, opt.gae_lambda)
            # the statistics stay fixed within a rollout, so the stored normalised
            # observations and log-probabilities agree with the network being updated
            if opt.normalize_input:
                model.obs_norm.update(torch.cat(seen))
            try:
                metrics = self.ppo.update(self.storage, self.demos,
                                          cloning_weight(opt, self.iteration))
            except NonFiniteLoss as exc:
                raise self._diverged(exc) from exc
            self.step += per_iter
            self.iteration += 1
            elapsed = time.perf_counter() - t0
            metrics.update(self.episodes.summary())
            metrics["iteration"] = float(self.iteration)
            metrics["steps_per_s"] = (self.step - step0) / max(elapsed, 1e-9)
            metrics["sim_fraction"] = self.sim_seconds / max(elapsed, 1e-9)
            if isinstance(env, CurriculumEnv):
                metrics.update(env.curriculum_metrics())
            ctx.log(self.step, metrics)
            self._periodic_saves(done=self.step >= ctx.total_steps)
        return "finished"

    def _collect(
        self, state: np.ndarray, goal: np.ndarray, obs: torch.Tensor
    ) -> tuple[np.ndarray, np.ndarray, torch.Tensor, list[torch.Tensor]] | None:
        """Fill the storage with one rollout; returns the next ``(state, goal, obs)`` and
        the observations acted on, or ``None`` when asked to stop.

        The rows are stepped in :attr:`groups`: while the simulator steps one group, the
        policy acts for the next (with one group this is the plain act-then-step loop).
        Every copy still sees its own steps in order, with the same policy.
        """
        ctx, env = self.ctx, self.env
        state, goal, obs = state.copy(), goal.copy(), obs.clone()
        seen: list[torch.Tensor] = []
        # the sink takes whole steps: two slots, since acting for step t + 1 of one
        # group comes before the last group's step t is back
        sink = ctx.transition_sink
        log = ([_StepLog(env.num_envs, state.shape[1], goal.shape[1],
                         self.task.action_size) for _ in range(2)]
               if sink is not None else None)
        in_flight: list[int] = []
        horizon = self.opt.horizon_length
        try:
            for g in range(len(self.groups)):
                self._start(0, g, state, goal, obs, seen, log, in_flight)
            for t in range(horizon):
                for g in range(len(self.groups)):
                    if ctx.should_stop():
                        return None
                    self._finish(t, g, state, goal, obs, log, in_flight)
                    if t + 1 < horizon:
                        self._start(t + 1, g, state, goal, obs, seen, log, in_flight)
                if log is not None and sink is not None:
                    log[t % 2].write(sink)
        finally:
            self._drain(in_flight)
        self.storage.mark_full()
        return state, goal, obs, seen

    def _selector(self, rows: np.ndarray) -> tuple[Any, Any]:
        """How to index a group's rows in numpy and torch (a view when it is every row)."""
        if np.array_equal(rows, np.arange(self.env.num_envs)):
            return slice(None), slice(None)
        return rows, torch.as_tensor(rows, device=self.device)

    def _start(self, t: int, g: int, state: np.ndarray, goal: np.ndarray,
               obs: torch.Tensor, seen: list[torch.Tensor], log: list[_StepLog] | None,
               in_flight: list[int]) -> None:
        """Act for group ``g`` at step ``t`` and send its step to the simulator."""
        rows, idx = self.groups[g]
        obs_g = obs[idx]
        if isinstance(idx, slice):  # a view, and _finish writes the next obs into obs
            obs_g = obs_g.clone()
        seen.append(obs_g)
        obs_n = self.model.normalize_obs(obs_g)
        out = self.ppo.act(obs_n)
        self.storage.add_policy(t, idx, obs_n, out.actions, out.log_probs, out.mu,
                                out.log_std, out.values)
        action = out.actions.clamp(-1.0, 1.0).cpu().numpy()
        if log is not None:
            log[t % 2].before(rows, state, goal, action)
        self.env.step_async(g, action)
        in_flight.append(g)

    def _finish(self, t: int, g: int, state: np.ndarray, goal: np.ndarray,
                obs: torch.Tensor, log: list[_StepLog] | None, in_flight: list[int]
                ) -> None:
        """Take group ``g``'s step ``t`` back: store it and advance the group's rows."""
        opt, model = self.opt, self.model
        clock = time.perf_counter()
        res = self.env.step_wait(g)
        self.sim_seconds += time.perf_counter() - clock
        in_flight.remove(g)
        rows, idx = self.groups[g]
        term = np.asarray(res.terminated, dtype=bool)
        trunc = np.asarray(res.truncated, dtype=bool)
        done = term | trunc
        final_values = torch.zeros(len(term), device=self.device)
        boot = trunc & ~term
        if opt.bootstrap_truncation and boot.any():
            final_obs = self._observe(res.info["final_state"][boot], goal[rows][boot])
            where = torch.as_tensor(np.flatnonzero(boot), device=self.device)
            final_values[where] = self.ppo.value(model.normalize_obs(final_obs))
        reward = torch.as_tensor(res.reward, dtype=torch.float32, device=self.device)
        self.storage.add_outcome(t, idx, reward * opt.reward_scale,
                                 torch.as_tensor(term, device=self.device),
                                 torch.as_tensor(trunc, device=self.device), final_values)
        if log is not None:
            next_state = res.state
            if done.any():
                next_state = np.where(done[:, None], res.info["final_state"], res.state)
            log[t % 2].after(rows, next_state, res.reward, term, trunc)
        self.episodes.add(res.info, done)
        state[rows] = res.state
        goal[rows] = res.goal
        obs[idx] = self._observe(res.state, res.goal)

    def _drain(self, in_flight: list[int]) -> None:
        """Wait for the steps still in flight (after a stop or an error)."""
        while in_flight:
            g = in_flight.pop(0)
            try:
                self.env.step_wait(g)
            except Exception:  # the workers may be gone already (Ctrl-C)
                in_flight.clear()

    def _periodic_saves(self, done: bool) -> None:
        opt, it = self.opt, self.iteration
        if it % opt.save_every == 0 or done:
            self.save_checkpoint(f"step_{self.step:012d}")
            self._prune()
        if it % opt.save_last_every == 0 or it % opt.save_every == 0 or done:
            score = self.episodes.summary().get("episode_reward")
            better = score is not None and it >= opt.save_best_after and score > self.best_score
            if better:
                self.best_score = score
                self.save_checkpoint("best")
            self.save_checkpoint("last")
