"""What a campaign's row says of a run beyond the mission's summary: the energy it drew and its charge stops, read
off ``sim/battery`` as the recorder writes it (:class:`BatteryMeter`), its perturbations' kind and severity, and its
power model's class.

Pure folds of what a worker already has: :func:`arcus.runtime.evaluation.campaign.run_pair` calls them for each row.
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

__all__ = ["BatteryMeter", "kind_and_severity", "power_class"]


class BatteryMeter:
    """A recorder observer that integrates the true power drawn (mWh) and counts charge stops from ``sim/battery``."""

    def __init__(self) -> None:
        self.energy_mwh = 0.0
        self.charge_stops = 0
        self._last: tuple[float, float] | None = None  # (sim s, W)
        self._charging = False

    def open(self) -> None:
        """Nothing to open."""

    def publish(self, topic: str, schema: str, document: bytes, payload: bytes, log_ns: int) -> None:
        """Fold one battery report in: the power held since the last report, a charge stop when charging starts."""
        if not (topic == "sim/battery" or topic.endswith("/sim/battery")):
            return
        try:
            body = json.loads(payload)
            power, charging = float(body["power_w"]), bool(body["charging"])
        except (ValueError, KeyError, TypeError):
            return
        t = log_ns / 1e9
        if self._last is not None and t > self._last[0]:
            self.energy_mwh += self._last[1] * (t - self._last[0]) / 3.6  # W x s = J; 1 mWh = 3.6 J
        self._last = (t, power)
        if charging and not self._charging:
            self.charge_stops += 1
        self._charging = charging

    def close(self) -> None:
        """Nothing to close."""


def kind_and_severity(perturbation: dict[str, Any]) -> tuple[str, str]:
    """The kind of a spec's perturbations (none, obstacle, battery or mixed) and their one severity (or mixed)."""
    labels = [
        e.get("type", "")
        for entries in (perturbation.get("perturbSeqs") or {}).values()
        if isinstance(entries, list)
        for e in entries
        if isinstance(e, dict)
    ]
    kinds = {str(x)[:2] for x in labels}
    kind = {frozenset(): "none", frozenset({"op"}): "obstacle", frozenset({"bp"}): "battery"}.get(
        frozenset(kinds), "mixed"
    )
    severities = Counter(str(x)[3:] for x in labels)
    severity = severities.most_common(1)[0][0] if len(severities) == 1 else ("mixed" if severities else "")
    return kind, severity


def power_class(model: int | str) -> str:
    """The difficulty class of a power model (``""`` for a model given by name or of no class)."""
    from arcus.runtime.domain import cp1

    if not isinstance(model, int):
        return ""
    for name, ids in cp1.power_model_difficulty().items():
        if model in ids:
            return name
    return ""
