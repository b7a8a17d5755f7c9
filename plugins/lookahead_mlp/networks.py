"""The networks: the paper's MLP block stack and the modular single-joint model.

Both map a batch of ``(state, action)`` to *normalised state deltas* of the predicted
components (every component but ``prev_action``); :mod:`lookahead_mlp.models` turns
those into next states.
"""

from __future__ import annotations

import copy

import torch
from torch import nn
from torch.nn.utils.fusion import fuse_linear_bn_eval

from lookahead_cli.contracts import StateLayout
from lookahead_cli.errors import UserError
from lookahead_cli.nn.normalizer import RunningNormalizer


def mlp_blocks(in_size: int, hidden: int, blocks: int, dropout: float) -> nn.Sequential:
    """``blocks`` times (Linear, BatchNorm1d, ReLU, Dropout): the paper's block."""
    layers: list[nn.Module] = []
    for i in range(blocks):
        layers += [nn.Linear(in_size if i == 0 else hidden, hidden), nn.BatchNorm1d(hidden),
                   nn.ReLU(), nn.Dropout(dropout)]
    return nn.Sequential(*layers)


def fuse_for_inference(seq: nn.Sequential) -> nn.Sequential:
    """An eval-only copy of ``seq``: each Linear + BatchNorm1d folded into one Linear,
    Dropout dropped, ReLU in place. Exact in eval mode (BatchNorm is then affine)."""
    mods, out, i = list(seq), [], 0
    while i < len(mods):
        m = mods[i]
        if isinstance(m, nn.Linear) and i + 1 < len(mods) and isinstance(mods[i + 1],
                                                                         nn.BatchNorm1d):
            out.append(fuse_linear_bn_eval(m.eval(), mods[i + 1].eval()))
            i += 2
            continue
        if isinstance(m, nn.Sequential):
            out.append(fuse_for_inference(m))
        elif isinstance(m, nn.ReLU):
            out.append(nn.ReLU(inplace=True))
        elif not isinstance(m, nn.Dropout):
            out.append(copy.deepcopy(m))
        i += 1
    return nn.Sequential(*out)


class StateParts:
    """Which parts of a state a model predicts, copies from the action, or renormalises.

    Args:
        layout: the state layout.
        action_size: the action length.

    Raises:
        UserError: a ``prev_action`` component whose size is not ``action_size``.
    """

    def __init__(self, layout: StateLayout, action_size: int) -> None:
        self.layout = layout
        self.action_size = action_size
        slices = layout.slices()
        self.prev_action: slice | None = slices.get("prev_action")
        if self.prev_action is not None:
            size = self.prev_action.stop - self.prev_action.start
            if size != action_size:
                raise UserError(f"state layout {layout.describe()} has prev_action[{size}] "
                                f"but actions have {action_size} values")
        #: (name, slice in the state, slice in the predicted vector)
        self.predicted: list[tuple[str, slice, slice]] = []
        offset = 0
        for name, s in slices.items():
            if name == "prev_action":
                continue
            n = s.stop - s.start
            self.predicted.append((name, s, slice(offset, offset + n)))
            offset += n
        self.size = offset
        self.index = torch.tensor(
            [i for _, s, _ in self.predicted for i in range(s.start, s.stop)], dtype=torch.long)
        quat = slices.get("object_quat")
        self.quat = quat if quat is not None and quat.stop - quat.start == 4 else None

    def pred_slice(self, name: str) -> slice:
        """Slice of component ``name`` within the predicted vector."""
        for n, _, p in self.predicted:
            if n == name:
                return p
        raise KeyError(name)

    def gather(self, state: torch.Tensor) -> torch.Tensor:
        """The predicted components of ``state`` ``[B, P]``."""
        return torch.cat([state[:, s] for _, s, _ in self.predicted], dim=1)


class DeltaNet(nn.Module):
    """Base of the networks: input normalisers and the delta normaliser (all buffers)."""

    def __init__(self, parts: StateParts) -> None:
        super().__init__()
        self.parts = parts
        self.state_norm = RunningNormalizer(parts.layout.size, eps=1e-8, clip=10.0)
        self.action_norm = RunningNormalizer(parts.action_size, eps=1e-8, clip=10.0)
        self.delta_norm = RunningNormalizer(parts.size, eps=1e-12, clip=None)

    @torch.no_grad()
    def inference_copy(self) -> DeltaNet:
        """A copy for fast prediction: every block sequence fused (see
        :func:`fuse_for_inference`), in eval mode, without gradients."""
        was_training = self.training
        self.eval()
        twin = copy.deepcopy(self)
        for name, child in list(twin.named_children()):
            if isinstance(child, nn.Sequential):
                setattr(twin, name, fuse_for_inference(child))
        self.train(was_training)
        twin.eval()
        for p in twin.parameters():
            p.requires_grad_(False)
        return twin

    def inputs(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.state_norm(state), self.action_norm(action)], dim=1)

    def forward_aux(self, state: torch.Tensor, action: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Normalised deltas ``[B, P]`` and an auxiliary output (or ``None``)."""
        raise NotImplementedError

    def aux_target(self, target: torch.Tensor) -> torch.Tensor:
        """The target of the auxiliary output, from the normalised delta targets."""
        raise NotImplementedError(f"{type(self).__name__} has no auxiliary output")

    def forward(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.forward_aux(state, action)[0]


class MLPNet(DeltaNet):
    """The paper's model: blocks of Linear, BatchNorm1d, ReLU, Dropout, then a Linear head."""

    def __init__(self, parts: StateParts, hidden: int, blocks: int, dropout: float) -> None:
        super().__init__(parts)
        self.body = mlp_blocks(parts.layout.size + parts.action_size, hidden, blocks, dropout)
        self.head = nn.Linear(hidden, parts.size)

    def forward_aux(self, state: torch.Tensor, action: torch.Tensor
                    ) -> tuple[torch.Tensor, None]:
        return self.head(self.body(self.inputs(state, action))), None


class ModularNet(DeltaNet):
    """A single-joint model shared by every joint, whose predictions feed the main MLP.

    The single-joint model maps one joint's normalised ``(position, velocity, action)``
    (plus, optionally, a learned joint embedding) to that joint's normalised
    ``(delta position, delta velocity)``. The main MLP sees the state, the action and
    every joint's single-joint prediction, and predicts all deltas; for the joints its
    output is a correction added to the single-joint prediction.

    Args:
        parts: the state parts.
        hidden, blocks, dropout: the main MLP.
        joint_hidden, joint_blocks: the single-joint model.
        embedding: size of the per-joint embedding (0: none).
        joint_actuator: action index of each joint, or ``None`` (see
            :class:`~lookahead_mlp.options.ModularOptions`).

    Raises:
        UserError: a layout without ``joint_pos`` and ``joint_vel`` of one size, or a bad
            ``joint_actuator``.
    """

    def __init__(self, parts: StateParts, hidden: int, blocks: int, dropout: float,
                 joint_hidden: int, joint_blocks: int, embedding: int,
                 joint_actuator: list[int] | None) -> None:
        super().__init__(parts)
        layout = parts.layout
        if not (layout.has("joint_pos") and layout.has("joint_vel")):
            raise UserError(f"the modular model needs joint_pos and joint_vel in the state "
                            f"layout; got {layout.describe()}")
        self.jp, self.jv = layout.slice("joint_pos"), layout.slice("joint_vel")
        joints = self.jp.stop - self.jp.start
        if self.jv.stop - self.jv.start != joints:
            raise UserError(f"the modular model needs as many joint velocities as positions; "
                            f"got {layout.describe()}")
        self.joints = joints
        actions = parts.action_size
        if joint_actuator is None and actions == joints:
            joint_actuator = list(range(joints))
        if joint_actuator is not None:
            if len(joint_actuator) != joints or not all(0 <= a < actions for a in joint_actuator):
                raise UserError(f"joint_actuator needs {joints} action indices in "
                                f"[0, {actions}); got {joint_actuator}")
            self.register_buffer("actuator", torch.tensor(joint_actuator, dtype=torch.long))
            action_in = 1
        else:  # under-actuated fallback: every joint sees every action and who it is
            self.actuator = None
            embedding = max(embedding, 4)
            action_in = actions
        self.embedding = nn.Parameter(torch.randn(joints, embedding) * 0.1) if embedding else None
        self.joint_net = nn.Sequential(
            mlp_blocks(2 + action_in + embedding, joint_hidden, joint_blocks, dropout),
            nn.Linear(joint_hidden, 2))
        self.body = mlp_blocks(layout.size + actions + 2 * joints, hidden, blocks, dropout)
        self.head = nn.Linear(hidden, parts.size)
        self.pjp, self.pjv = parts.pred_slice("joint_pos"), parts.pred_slice("joint_vel")

    def joint_inputs(self, ns: torch.Tensor, na: torch.Tensor) -> torch.Tensor:
        """Single-joint inputs ``[B * J, in]`` from normalised state and action."""
        b = ns.shape[0]
        feats = [ns[:, self.jp].unsqueeze(-1), ns[:, self.jv].unsqueeze(-1)]
        if self.actuator is not None:
            feats.append(na[:, self.actuator].unsqueeze(-1))
        else:
            feats.append(na.unsqueeze(1).expand(b, self.joints, na.shape[1]))
        if self.embedding is not None:
            feats.append(self.embedding.unsqueeze(0).expand(b, -1, -1))
        return torch.cat(feats, dim=-1).reshape(b * self.joints, -1)

    def aux_target(self, target: torch.Tensor) -> torch.Tensor:
        """Joint targets in the order of the auxiliary output: positions, velocities."""
        return torch.cat([target[:, self.pjp], target[:, self.pjv]], dim=1)

    def forward_aux(self, state: torch.Tensor, action: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor]:
        ns, na = self.state_norm(state), self.action_norm(action)
        b = ns.shape[0]
        joint = self.joint_net(self.joint_inputs(ns, na)).reshape(b, self.joints, 2)
        joint_flat = torch.cat([joint[..., 0], joint[..., 1]], dim=1)  # [B, 2J]: pos, vel
        out = self.head(self.body(torch.cat([ns, na, joint_flat], dim=1)))
        correction = torch.zeros_like(out)
        correction[:, self.pjp] = joint[..., 0]
        correction[:, self.pjv] = joint[..., 1]
        return out + correction, joint_flat
