"""Errors the robot layer raises. Each one says where and what to do; the CLI prints them."""

from __future__ import annotations


class ArmError(Exception):
    """Base of every error armscript reports to a user. ``exit_code`` is what the CLI returns."""

    exit_code = 1

    def __init__(self, message: str, help: str | None = None):
        super().__init__(message)
        self.message = message
        self.help = help

    def render(self) -> str:
        text = f"error: {self.message}"
        if self.help:
            text += f"\n  help: {self.help}"
        return text


class UsageError(ArmError):
    """Bad command-line usage or unreadable input (exit code 2)."""

    exit_code = 2


class ProfileError(ArmError):
    """A robot profile that is missing, unreadable or malformed; names the file and key."""

    exit_code = 2

    def __init__(self, source: str, key: str | None, message: str, help: str | None = None):
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {message}", help)
        self.source = source
        self.key = key


class ServoRangeError(ArmError):
    """A joint angle or tick value outside the profile's limits."""

    def __init__(self, message: str, index: int, joint: str, help: str | None = None):
        super().__init__(message, help)
        self.index = index
        self.joint = joint
