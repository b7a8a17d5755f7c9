"""The ``mlp`` and ``modular`` dynamics plugins (entry points in ``pyproject.toml``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from pydantic import BaseModel

from lookahead_cli.contracts import DynamicsPlugin, StateLayout

from . import training
from .models import DeltaDynamics, load_model
from .options import MLPOptions, ModularOptions


class _DeltaPlugin(DynamicsPlugin):
    """Shared create / fit / load of the delta models."""

    name = ""

    def create(self, layout: StateLayout, action_size: int, options: BaseModel,
               device: torch.device) -> DeltaDynamics:
        """A new, untrained model for ``layout`` and ``action_size``.

        Raises:
            UserError: a layout the model cannot handle (named in the message).
        """
        if not isinstance(options, self.Options):
            options = self.Options.model_validate(
                options.model_dump() if isinstance(options, BaseModel) else options)
        return DeltaDynamics(self.name, layout, action_size, options, device)

    def fit(self, model: Any, data: Any, options: BaseModel, ctx: Any) -> dict[str, Any]:
        """Fit on ``data`` (:class:`~lookahead_cli.data.reader.DatasetSplits`).

        ``ctx`` is a :class:`~lookahead_cli.contracts.TrainContext`; see
        :func:`lookahead_mlp.training.fit`.
        """
        return training.fit(model, data, options, ctx)

    def load(self, directory: Path, device: torch.device) -> DeltaDynamics:
        """Load a model saved by this plugin."""
        return load_model(directory, device, self.name)


class MLPDynamics(_DeltaPlugin):
    """The paper's MLP: blocks of Linear, BatchNorm1d, ReLU, Dropout(0.2); normalised deltas."""

    Options = MLPOptions
    summary = "MLP of normalised state deltas (Linear-BatchNorm-ReLU-Dropout blocks; paper)"
    name = "mlp"


class ModularDynamics(_DeltaPlugin):
    """The paper's modular model: a shared single-joint model feeding the MLP."""

    Options = ModularOptions
    summary = "single-joint model shared over joints, feeding the MLP (paper, fully actuated)"
    name = "modular"
