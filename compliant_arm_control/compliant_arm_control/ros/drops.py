"""Limb states a node refuses (malformed CDR, implausible values), counted by reason."""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..joint_state_cdr import JointStateDecodeError
from ..safety import DROP_REASONS, InvalidLimbState


class InputDrops:
    """Decode and check raw limb states; count what is refused, keep the last reason."""

    def __init__(self) -> None:
        self.counts = dict.fromkeys(DROP_REASONS, 0)
        self.last = ""

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def accept(self, data: bytes, decode: Callable[[bytes], Any], check: Callable[[Any], Any]) -> tuple[Any, Any] | None:
        """(message, check(message)) of a raw sample, or None (counted) when either step refuses it."""
        try:
            msg = decode(data)
            return msg, check(msg)
        except JointStateDecodeError as exc:
            self._count("malformed", exc)
        except InvalidLimbState as exc:
            self._count(exc.kind, exc)
        return None

    def _count(self, kind: str, exc: Exception) -> None:
        self.counts[kind] += 1
        self.last = str(exc)
