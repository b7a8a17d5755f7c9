"""Pieces of ``lookahead benchmark planner``: timing, the matmul roofline, stand-ins.

Roofline: one planning call runs under a dispatch mode that records every matrix
product (``mm``, ``addmm``, ``bmm``) with its shapes, strides and dtype. The same
products are then replayed as plain torch calls on fresh tensors of exactly that layout,
back to back, and timed in the same process: the time the floating-point work of the
networks takes with nothing else around it. ``ms_per_decision / roofline_ms`` is the
overhead factor of everything else (sampling, observation, reward, top-k, Python).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.utils._python_dispatch import TorchDispatchMode

from ..contracts import DynamicsModel, ParameterCount, Policy, StateLayout
from ..nn.normalizer import RunningNormalizer

_MATMULS = {
    torch.ops.aten.mm.default: "mm",
    torch.ops.aten.addmm.default: "addmm",
    torch.ops.aten.bmm.default: "bmm",
    torch.ops.aten.matmul.default: "matmul",
    # Under inference mode nn.Linear reaches the dispatcher as one ``linear`` call.
    torch.ops.aten.linear.default: "linear",
}


@dataclass(frozen=True)
class MatmulCall:
    """One recorded matrix product: op name and ``(shape, stride, dtype)`` per input."""

    op: str
    inputs: tuple[tuple[tuple[int, ...], tuple[int, ...], torch.dtype], ...]

    @property
    def flops(self) -> int:
        """Floating-point operations (2 per multiply-add)."""
        shapes = [shape for shape, _, _ in self.inputs]
        if self.op == "linear":  # x [..., K] @ weight [N, K]^T
            x, w = shapes[0], shapes[1]
            return 2 * math.prod(x[:-1]) * x[-1] * w[0]
        a, b = shapes[-2:] if self.op != "matmul" else shapes[:2]
        rows = math.prod(a[:-1]) if len(a) > 1 else 1
        cols = b[-1] if len(b) > 1 else 1
        return 2 * rows * a[-1] * cols

    def function(self) -> Callable[..., Any]:
        """The plain torch function that performs this product."""
        if self.op == "linear":
            return torch.nn.functional.linear
        return getattr(torch, self.op)


class _Recorder(TorchDispatchMode):
    def __init__(self) -> None:
        super().__init__()
        self.calls: list[MatmulCall] = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):  # noqa: ANN001
        name = _MATMULS.get(func)
        if name is not None:
            tensors = [a for a in args if isinstance(a, torch.Tensor)]
            self.calls.append(MatmulCall(name, tuple(
                (tuple(t.shape), tuple(t.stride()), t.dtype) for t in tensors)))
        return func(*args, **(kwargs or {}))


def record_matmuls(fn: Callable[[], Any]) -> list[MatmulCall]:
    """The matrix products ``fn()`` performs, in order."""
    with _Recorder() as rec:
        fn()
    return rec.calls


def replay(calls: list[MatmulCall], device: torch.device) -> Callable[[], None]:
    """A function that performs the recorded products on preallocated random tensors."""
    gen = torch.Generator(device=device).manual_seed(0)
    prepared = []
    for call in calls:
        args = []
        for shape, stride, dtype in call.inputs:
            size = sum((s - 1) * st for s, st in zip(shape, stride)) + 1 if shape else 1
            storage = torch.randn(size, generator=gen, device=device).to(dtype)
            args.append(torch.as_strided(storage, shape, stride))
        prepared.append((call.function(), args))

    def run() -> None:
        for fn, args in prepared:
            fn(*args)

    return run


def time_ms(fn: Callable[[], Any], min_time_s: float = 0.3, min_reps: int = 3,
            warmup: int = 2) -> float:
    """Median wall-clock milliseconds of ``fn()`` over at least ``min_reps`` calls."""
    for _ in range(warmup):
        fn()
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < min_reps or time.perf_counter() - start < min_time_s:
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
        if len(times) >= 1000:
            break
    return statistics.median(times)


# --------------------------------------------------------------------------- stand-ins

#: Stand-in actor-critic sizes: the ``ppo`` plugin's defaults (AllegroHandPPO units).
STANDIN_POLICY_UNITS = (512, 256, 128)
#: Stand-in dynamics sizes: three hidden layers of 512 (the issue's "512-wide model").
STANDIN_DYNAMICS_UNITS = (512, 512, 512)


def _mlp(sizes: list[int], act: type[nn.Module]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(act())
    return nn.Sequential(*layers)


class StandInPolicy(Policy, nn.Module):
    """Random-weight actor-critic shaped like the ``ppo`` plugin's default network.

    An ELU trunk of ``units``, then linear mean, log-std and value heads, with an
    observation normaliser; used when no policy plugin can build its own untrained
    network.
    """

    def __init__(self, obs_size: int, action_size: int,
                 units: tuple[int, ...] = STANDIN_POLICY_UNITS) -> None:
        nn.Module.__init__(self)
        self.obs_size, self.action_size = obs_size, action_size
        self.norm = RunningNormalizer(obs_size, clip=5.0)
        self.trunk = _mlp([obs_size, *units], nn.ELU)
        self.trunk.append(nn.ELU())
        self.mu = nn.Linear(units[-1], action_size)
        self.log_std = nn.Linear(units[-1], action_size)
        self.v = nn.Linear(units[-1], 1)
        self.eval()

    def _heads(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        h = self.trunk(self.norm.normalize(obs))
        return self.mu(h), self.log_std(h).clamp(-5.0, 1.0), self.v(h).squeeze(-1)

    def distribution_and_value(self, obs: torch.Tensor):
        mu, log_std, value = self._heads(obs)
        return torch.distributions.Normal(mu, log_std.exp(), validate_args=False), value

    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        mu, log_std, _ = self._heads(obs)
        a = mu if deterministic else mu + log_std.exp() * torch.randn_like(mu)
        return a.clamp(-1.0, 1.0)

    def save(self, directory: Path) -> None:  # pragma: no cover - never saved
        raise NotImplementedError("the stand-in policy is for benchmarks only")


class StandInDynamics(DynamicsModel, nn.Module):
    """Random-weight ReLU MLP predicting a state delta (benchmarks only)."""

    def __init__(self, layout: StateLayout, action_size: int,
                 units: tuple[int, ...] = STANDIN_DYNAMICS_UNITS) -> None:
        nn.Module.__init__(self)
        self.layout, self.action_size = layout, action_size
        self.net = _mlp([layout.size + action_size, *units, layout.size], nn.ReLU)
        with torch.no_grad():
            self.net[-1].weight.mul_(1e-3)
        self.eval()

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return state + self.net(torch.cat([state, action], dim=-1)).float()

    def save(self, directory: Path) -> None:  # pragma: no cover - never saved
        raise NotImplementedError("the stand-in model is for benchmarks only")


def parameter_count(obj: object) -> int | None:
    """Parameters of a policy or model that counts them (``ParameterCount``) or is an
    ``nn.Module``; ``None`` for one that does neither."""
    if isinstance(obj, ParameterCount):
        return int(obj.num_parameters())
    if isinstance(obj, nn.Module):
        return sum(p.numel() for p in obj.parameters())
    return None
