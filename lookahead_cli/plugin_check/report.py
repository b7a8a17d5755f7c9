"""What a check of a plugin reports: one :class:`CheckResult` per check, in a
:class:`CheckReport` that names the plugin."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

Status = Literal["pass", "fail", "skip"]


@dataclass
class CheckResult:
    """One check.

    Attributes:
        name: the check's name (``reward``, ``determinism``, ...).
        status: ``pass``, ``fail`` or ``skip``.
        detail: what was found (the first failure, or what was covered).
        error: the plugin's exception when the check failed by one.
    """

    name: str
    status: Status
    detail: str = ""
    error: BaseException | None = None


@dataclass
class CheckReport:
    """Every check of one plugin.

    Attributes:
        plugin: how the plugin is named (entry point and distribution).
        kind: ``simulator`` or ``dynamics``.
        results: the checks, in the order they ran.
        coverage: what the rollout went through (steps, successes, terminations, ...).
    """

    plugin: str
    kind: str
    results: list[CheckResult] = field(default_factory=list)
    coverage: dict[str, int] = field(default_factory=dict)

    @property
    def failures(self) -> list[CheckResult]:
        return [r for r in self.results if r.status == "fail"]

    @property
    def ok(self) -> bool:
        return not self.failures

    def add(self, name: str, status: Status, detail: str = "",
            error: BaseException | None = None) -> CheckResult:
        result = CheckResult(name, status, " ".join(detail.split()), error)
        self.results.append(result)
        return result

    def to_dict(self) -> dict[str, Any]:
        return {"plugin": self.plugin, "kind": self.kind, "ok": self.ok,
                "coverage": dict(self.coverage),
                "checks": [{"name": r.name, "status": r.status, "detail": r.detail}
                           for r in self.results]}

    def lines(self) -> list[str]:
        """One line per failed check, naming the check and the plugin."""
        return [f"check {r.name} failed for {self.plugin}: {r.detail}" for r in self.failures]


class Raised(Exception):
    """A plugin call raised; the check is already recorded as failed (by
    :func:`call_plugin`)."""


def call_plugin(report: CheckReport, check: str, what: str, fn: Any, *args: Any,
                **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``; an exception fails ``check`` (``what`` raised ...) and
    becomes :class:`Raised`."""
    try:
        return fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - a plugin fault is a failed check
        report.add(check, "fail", f"{what} raised {type(exc).__name__}: {exc}", exc)
        raise Raised from exc
