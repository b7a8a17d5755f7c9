"""The ``oracle`` dynamics plugin: plan with the simulator instead of a learned model.

``fit-dynamics --dynamics oracle`` fits nothing: it records which simulator (and options)
produced the dataset, and its report gives the oracle's one-step errors on the held-out
transitions like any model's. ``plan-eval --dynamics-run`` with that run plans through
the simulator (every imagined row set from its state and stepped once), which separates
the planner's limits from a learned model's errors: PPO-MPC with the oracle is the upper
bound of PPO-MPC with any model of that state. It is slow (one simulator step per
imagined row, in one process): use it with a small ``--trajectories``.

The simulator plugin must offer :class:`~lookahead_cli.contracts.TransitionOracle`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from pydantic import BaseModel, Field

from lookahead_cli import registry
from lookahead_cli.config import Options, SimulatorChoice, validate_options
from lookahead_cli.contracts import (
    DynamicsModel,
    DynamicsPlugin,
    Oracle,
    StateLayout,
    TrainContext,
    TransitionOracle,
)
from lookahead_cli.data.reader import DatasetSplits
from lookahead_cli.errors import UserError

META = "oracle.json"


class OracleOptions(Options):
    """Which simulator plays the model (default: the one that made the dataset)."""

    simulator: str | None = Field(None, description="Simulator plugin (None: the "
                                  "dataset's).")
    sim_options: dict[str, Any] | None = Field(
        None, description="Its options (None: the dataset's, as recorded when it was made).")


class OracleModel(DynamicsModel):
    """A :class:`DynamicsModel` whose predictions are simulator steps.

    Args:
        layout: the state layout it serves.
        action_size: the action length.
        simulator: the simulator plugin's name (``None`` until :meth:`configure`).
        sim_options: its options.
    """

    def __init__(self, layout: StateLayout, action_size: int, simulator: str | None = None,
                 sim_options: dict[str, Any] | None = None) -> None:
        self.layout, self.action_size = layout, int(action_size)
        self.simulator, self.sim_options = simulator, dict(sim_options or {})
        self._oracle: Oracle | None = None

    def configure(self, simulator: str, sim_options: dict[str, Any]) -> None:
        """Name the simulator (and options) that plays the model."""
        self.close()
        self.simulator, self.sim_options = simulator, dict(sim_options)

    def _open(self) -> Oracle:
        if self._oracle is not None:
            return self._oracle
        if self.simulator is None:
            raise UserError("the oracle model names no simulator: fit it on a dataset or "
                            "set dynamics.options.simulator")
        factory = registry.load("simulator", self.simulator)
        if not isinstance(factory, TransitionOracle):
            raise UserError(f"simulator '{self.simulator}' cannot serve as an oracle (it "
                            "offers no make_oracle)")
        choice = SimulatorChoice(name=self.simulator, options=self.sim_options)
        options = validate_options(factory, choice, "dynamics.options.sim_options")
        task = factory.make_task(options)
        if task.layout.components != self.layout.components:
            raise UserError(f"oracle: simulator '{self.simulator}' has state layout "
                            f"{task.layout.components}, the model serves "
                            f"{self.layout.components}")
        self._oracle = factory.make_oracle(options)
        return self._oracle

    @torch.no_grad()
    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Next states ``[B, S]``: one simulator step per row."""
        nxt = self._open().next_states(state.detach().cpu().numpy().astype(np.float32),
                                       action.detach().cpu().numpy().astype(np.float32))
        return torch.from_numpy(nxt).to(device=state.device, dtype=state.dtype)

    def save(self, directory: Path) -> None:
        """Write ``oracle.json`` (simulator, options, layout, action size)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        meta = {"simulator": self.simulator, "sim_options": self.sim_options,
                "layout": [list(c) for c in self.layout.components],
                "action_size": self.action_size}
        (directory / META).write_text(json.dumps(meta, indent=2))

    def close(self) -> None:
        """Free the simulator (it restarts on the next prediction)."""
        if self._oracle is not None:
            self._oracle.close()
            self._oracle = None


class OracleDynamics(DynamicsPlugin):
    """Factory of oracle models (entry point ``oracle``)."""

    Options: ClassVar[type[BaseModel]] = OracleOptions
    summary: ClassVar[str] = ("the simulator itself as the model (upper bound of "
                              "PPO-MPC; needs a simulator offering make_oracle)")

    def create(self, layout: StateLayout, action_size: int, options: BaseModel,
               device: torch.device) -> OracleModel:
        opts = OracleOptions.model_validate(options.model_dump())
        return OracleModel(layout, action_size, opts.simulator, opts.sim_options)

    def fit(self, model: DynamicsModel, data: DatasetSplits, options: BaseModel,
            ctx: TrainContext) -> dict[str, Any]:
        """Nothing to fit: take the dataset's simulator and options unless set."""
        if not isinstance(model, OracleModel):
            raise UserError("the oracle plugin fits only its own models")
        opts = OracleOptions.model_validate(options.model_dump())
        attrs = data.dataset.attrs
        simulator = opts.simulator or attrs.get("simulator")
        if not simulator:
            raise UserError("oracle: the dataset records no simulator; set "
                            "dynamics.options.simulator")
        sim_options = opts.sim_options if opts.sim_options is not None else \
            dict(attrs.get("sim_options") or {})
        model.configure(str(simulator), sim_options)
        return {"simulator": simulator, "fitted": False}

    def load(self, directory: Path, device: torch.device) -> OracleModel:
        path = Path(directory) / META
        try:
            meta = json.loads(path.read_text())
            layout = StateLayout(tuple((str(n), int(k)) for n, k in meta["layout"]))
            return OracleModel(layout, int(meta["action_size"]), meta["simulator"],
                               meta["sim_options"])
        except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise UserError(f"{path}: not an oracle model ({type(exc).__name__}: "
                            f"{exc})") from exc
