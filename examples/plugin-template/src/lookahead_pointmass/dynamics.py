"""The ``linear`` dynamics plugin: next_state = state + [state, action, 1] @ W, fitted by
ridge regression on the training split in one streamed pass."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from pydantic import Field
from safetensors.torch import load_file, save_file

from lookahead_cli.config import Options
from lookahead_cli.contracts import DynamicsModel, DynamicsPlugin, StateLayout
from lookahead_cli.errors import UserError
from lookahead_cli.runs import atomic_path


class LinearOptions(Options):
    """Options of the linear model."""

    ridge: float = Field(1e-6, ge=0, description="L2 regularisation of the least squares.")
    batch_size: int = Field(8192, gt=0, description="Rows read per pass over the data.")


class LinearModel(DynamicsModel):
    """A linear model of the state delta."""

    def __init__(self, layout: StateLayout, action_size: int, device: torch.device) -> None:
        self.layout = layout
        self.action_size = action_size
        self.device = device
        self.weight = torch.zeros(layout.size + action_size + 1, layout.size, device=device)

    def _features(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        ones = torch.ones(state.shape[0], 1, dtype=state.dtype, device=state.device)
        return torch.cat([state, action, ones], dim=-1)

    @torch.no_grad()
    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = self._features(state.to(self.device), action.to(self.device))
        return state.to(self.device) + x @ self.weight

    def save(self, directory: Path) -> None:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        with atomic_path(directory / "weights.safetensors") as tmp:
            save_file({"weight": self.weight.cpu().contiguous()}, str(tmp))
        meta = {"layout": self.layout.to_dict(), "action_size": self.action_size}
        with atomic_path(directory / "meta.json") as tmp:
            tmp.write_text(json.dumps(meta))


class LinearDynamics(DynamicsPlugin):
    """Factory the ``linear`` entry point names."""

    Options = LinearOptions
    summary = "Template plugin: a linear state-delta model fitted by ridge regression."

    def create(self, layout, action_size, options, device) -> LinearModel:
        return LinearModel(layout, action_size, device)

    def fit(self, model: LinearModel, data: Any, options: LinearOptions, ctx: Any) -> dict:
        if data.layout != model.layout:
            raise UserError(f"dataset layout {data.layout.describe()} differs from the "
                            f"linear model's {model.layout.describe()}")
        n_in = model.weight.shape[0]
        xtx = torch.zeros(n_in, n_in, dtype=torch.float64)
        xty = torch.zeros(n_in, model.layout.size, dtype=torch.float64)
        rows = 0
        for batch in data.train.iter_batches(options.batch_size, shuffle=False, seed=ctx.seed):
            s = torch.as_tensor(batch["state"], dtype=torch.float64)
            a = torch.as_tensor(batch["action"], dtype=torch.float64)
            y = torch.as_tensor(batch["next_state"], dtype=torch.float64) - s
            x = torch.cat([s, a, torch.ones(s.shape[0], 1, dtype=torch.float64)], -1)
            xtx += x.T @ x
            xty += x.T @ y
            rows += s.shape[0]
        eye = torch.eye(n_in, dtype=torch.float64) * options.ridge * max(rows, 1)
        model.weight = torch.linalg.solve(xtx + eye, xty).to(torch.float32).to(model.device)
        ctx.log(1, {"rows": rows})
        return {"rows": rows}

    def load(self, directory: Path, device: torch.device) -> LinearModel:
        directory = Path(directory)
        meta = json.loads((directory / "meta.json").read_text())
        model = LinearModel(StateLayout.from_dict(meta["layout"]), meta["action_size"], device)
        model.weight = load_file(str(directory / "weights.safetensors"))["weight"].to(device)
        return model
