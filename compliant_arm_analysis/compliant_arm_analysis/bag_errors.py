"""What reading a bag can go wrong with: errors that stop it, warnings for data lost on the way."""
from __future__ import annotations


class BagError(ValueError):
    """A bag that cannot be read as asked; the message names the file, topic or type at fault."""


class MissingTopicError(BagError, KeyError):
    """A topic asked for that the bag does not have."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class BagWarning(UserWarning):
    """Data lost to truncation or corruption; the rest of the bag was read."""
