"""Dynamics models: a network of normalised deltas wrapped as a :class:`DynamicsModel`.

The wrapper owns everything the planner must not see: input normalisation, the delta
targets, which outputs are not predicted (the ``prev_action`` part of the next state is
the action itself), and the renormalisation of the orientation quaternion.

On disk (``save``/``load``)::

    model.safetensors   every weight and buffer, normalisers included
    model.json          format, plugin name, state layout, action size, options and the
                        normaliser statistics (readable copies of those in the weights)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from pydantic import BaseModel, ValidationError
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save

from lookahead_cli.config import format_validation_error
from lookahead_cli.contracts import DynamicsModel, StateLayout
from lookahead_cli.errors import UserError
from lookahead_cli.runs import atomic_write_bytes, atomic_write_json

from .networks import DeltaNet, MLPNet, ModularNet, StateParts
from .options import MLPOptions, ModularOptions

FORMAT = "lookahead.dynamics"
FORMAT_VERSION = 1
WEIGHTS, META = "model.safetensors", "model.json"


class DeltaDynamics(DynamicsModel):
    """``next_state = state + delta(state, action)`` with a learned, normalised delta.

    Args:
        plugin: the plugin name (``mlp`` or ``modular``), recorded on save.
        layout: the state layout.
        action_size: the action length.
        options: the plugin's options.
        device: where the network lives.
    """

    def __init__(self, plugin: str, layout: StateLayout, action_size: int,
                 options: BaseModel, device: torch.device) -> None:
        self.plugin = plugin
        self.layout = layout
        self.action_size = int(action_size)
        self.options = options
        self.device = torch.device(device)
        self.parts = StateParts(layout, self.action_size)
        self.net: DeltaNet = build_net(plugin, self.parts, options).to(self.device)
        self.net.eval()
        self._fast: DeltaNet | None = None
        self._fast_key: tuple = ()

    # -- the planner's view ----------------------------------------------------------

    @torch.no_grad()
    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Next states ``[B, S]`` (eval mode, no gradient, deterministic).

        Actions are clipped to ``[-1, 1]`` (what the simulator applies).
        """
        net = self.inference_net()
        state = state.to(self.device, torch.float32)
        action = action.to(self.device, torch.float32).clamp(-1.0, 1.0)
        delta = net.delta_norm.denormalize(net(state, action))
        return self.compose(state, action, delta)

    def inference_net(self) -> DeltaNet:
        """The fused eval-mode copy of the network, rebuilt whenever a weight or buffer
        changed (training steps and ``load_state_dict`` bump tensor versions)."""
        if self.net.training:
            self.net.eval()
        key = tuple((id(t), t._version) for t in (*self.net.parameters(),
                                                   *self.net.buffers()))
        if self._fast is None or key != self._fast_key:
            self._fast = self.net.inference_copy()
            self._fast_key = key
        return self._fast

    def compose(self, state: torch.Tensor, action: torch.Tensor, delta: torch.Tensor
                ) -> torch.Tensor:
        """The next state from a state, an action and predicted deltas ``[B, P]``."""
        nxt = torch.empty_like(state)
        for _name, s, p in self.parts.predicted:
            nxt[:, s] = state[:, s] + delta[:, p]
        q = self.parts.quat
        if q is not None:
            nxt[:, q] = torch.nn.functional.normalize(nxt[:, q], dim=1)
        if self.parts.prev_action is not None:
            nxt[:, self.parts.prev_action] = action
        return nxt

    # -- training helpers ------------------------------------------------------------

    def deltas(self, state: torch.Tensor, next_state: torch.Tensor) -> torch.Tensor:
        """True deltas ``[B, P]`` of the predicted components.

        The next quaternion is first put in the hemisphere of the current one (``q`` and
        ``-q`` are one rotation; simulators flip the sign, which would otherwise make
        deltas of up to 2 on a unit quaternion).
        """
        q = self.parts.quat
        if q is not None:
            dot = (state[:, q] * next_state[:, q]).sum(dim=1, keepdim=True)
            next_state = next_state.clone()
            next_state[:, q] = torch.where(dot < 0, -next_state[:, q], next_state[:, q])
        return self.parts.gather(next_state) - self.parts.gather(state)

    def targets(self, state: torch.Tensor, next_state: torch.Tensor) -> torch.Tensor:
        """Normalised delta targets ``[B, P]``."""
        return self.net.delta_norm.normalize(self.deltas(state, next_state))

    @torch.no_grad()
    def update_normalizers(self, state: torch.Tensor, action: torch.Tensor,
                           next_state: torch.Tensor) -> None:
        """Fold a batch of transitions into the input and delta statistics."""
        self.net.state_norm.update(state)
        self.net.action_norm.update(action.clamp(-1.0, 1.0))
        self.net.delta_norm.update(self.deltas(state, next_state))

    def loss(self, state: torch.Tensor, action: torch.Tensor, next_state: torch.Tensor,
             aux_weight: float = 0.0) -> torch.Tensor:
        """Mean squared error of the normalised deltas (plus the auxiliary joint loss)."""
        action = action.clamp(-1.0, 1.0)
        pred, aux = self.net.forward_aux(state, action)
        target = self.targets(state, next_state)
        loss = torch.mean((pred - target) ** 2)
        if aux is not None and aux_weight > 0:
            aux_target = self.net.aux_target(target)
            loss = loss + aux_weight * torch.mean((aux - aux_target) ** 2)
        return loss

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.net.parameters())

    # -- persistence -----------------------------------------------------------------

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {k: v.detach().cpu().contiguous() for k, v in self.net.state_dict().items()}

    def save(self, directory: Path) -> None:
        """Write ``model.safetensors`` and ``model.json`` into ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(directory / WEIGHTS, st_save(self.state_dict()))
        norms = {}
        for name in ("state_norm", "action_norm", "delta_norm"):
            norm = getattr(self.net, name)
            norms[name] = {"mean": norm.mean.tolist(), "std": norm.std.tolist(),
                           "count": float(norm.count)}
        atomic_write_json(directory / META, {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "plugin": self.plugin,
            "layout": self.layout.to_dict(),
            "action_size": self.action_size,
            "predicted": [name for name, _, _ in self.parts.predicted],
            "options": self.options.model_dump(mode="json"),
            "num_parameters": self.num_parameters(),
            "normalizers": norms,
        })


def build_net(plugin: str, parts: StateParts, options: Any) -> DeltaNet:
    """The network of ``plugin`` for these options."""
    if plugin == "modular":
        return ModularNet(parts, options.hidden_size, options.num_blocks, options.dropout,
                          options.joint_hidden_size, options.joint_num_blocks,
                          options.joint_embedding_size, options.joint_actuator)
    return MLPNet(parts, options.hidden_size, options.num_blocks, options.dropout)


OPTIONS = {"mlp": MLPOptions, "modular": ModularOptions}


def load_model(directory: Path, device: torch.device, plugin: str) -> DeltaDynamics:
    """Load a model that :meth:`DeltaDynamics.save` wrote.

    Raises:
        UserError: missing files, another format or plugin, bad options, or weights
            that do not fit the recorded architecture.
    """
    directory = Path(directory)
    meta_path, weights_path = directory / META, directory / WEIGHTS
    for path in (meta_path, weights_path):
        if not path.is_file():
            raise UserError(f"dynamics model: {path} not found")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise UserError(f"dynamics model: {meta_path} is not valid JSON") from exc
    if meta.get("format") != FORMAT or int(meta.get("format_version", -1)) != FORMAT_VERSION:
        raise UserError(f"dynamics model: {meta_path} is not a {FORMAT} v{FORMAT_VERSION} file")
    if meta.get("plugin") != plugin:
        raise UserError(f"dynamics model in {directory} was saved by plugin "
                        f"'{meta.get('plugin')}', not '{plugin}'")
    try:
        options = OPTIONS[plugin].model_validate(meta["options"])
    except ValidationError as exc:
        raise UserError(f"dynamics model {meta_path}: "
                        f"{format_validation_error(exc, 'options')}") from exc
    layout = StateLayout.from_dict(meta["layout"])
    model = DeltaDynamics(plugin, layout, int(meta["action_size"]), options, device)
    try:
        weights = st_load(weights_path.read_bytes())
        model.net.load_state_dict(weights, strict=True)
    except Exception as exc:  # noqa: BLE001 - a corrupt or mismatched file is one line
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"dynamics model: cannot load {weights_path}: {first}") from exc
    model.net.to(model.device)
    model.net.eval()
    return model
