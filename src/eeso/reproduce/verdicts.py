"""A claim of the paper, judged: :class:`Claim`, its verdicts, its JSON and Markdown."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

VERDICTS = ("holds", "partly holds", "does not hold")


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims, judged.

    ``paper`` quotes the claim, ``figure`` names what it is about; ``verdict`` and
    ``detail`` hold under the paper's own conditions (``conditions``), ``broader_verdict``
    and ``broader`` under the broader ones (``broader_conditions``). Verdicts are
    "holds", "partly holds" or "does not hold".
    """

    key: str
    paper: str
    figure: str
    conditions: str
    verdict: str
    detail: str
    broader_conditions: str
    broader_verdict: str
    broader: str
    numbers: Mapping[str, Any]

    @property
    def holds(self) -> bool:
        """Whether the claim holds under the paper's own conditions."""
        return self.verdict == "holds"

    def to_json(self) -> dict[str, Any]:
        """The claim and its verdict as a JSON-ready dict."""
        return {
            "key": self.key,
            "paper": self.paper,
            "figure": self.figure,
            "conditions": self.conditions,
            "verdict": self.verdict,
            "holds": self.holds,
            "detail": self.detail,
            "broader_conditions": self.broader_conditions,
            "broader_verdict": self.broader_verdict,
            "broader": self.broader,
            "numbers": dict(self.numbers),
        }

    def markdown(self) -> str:
        """The report's bullet: the quote, the figure, both verdicts with their numbers."""

        def cap(text: str) -> str:
            return text[:1].upper() + text[1:]

        return (
            f'- **"{self.paper}"** ({self.figure}).\n'
            f"  - *Paper's conditions ({self.conditions}):* **{self.verdict}**. "
            f"{cap(self.detail)}\n"
            f"  - *Broader ({self.broader_conditions}):* **{self.broader_verdict}**. "
            f"{cap(self.broader)}"
        )


__all__ = ["VERDICTS", "Claim"]
