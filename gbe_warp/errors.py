"""Exceptions of our own, so the CLI can turn every user mistake into one clear line."""

from __future__ import annotations


class GbeError(Exception):
    """Base class of every error gbe-warp raises on purpose (bad input, not a bug)."""


def one_line(text: object) -> str:
    """`text` with line breaks and other control characters escaped: an error stays one line even
    when it quotes a key or a value a user wrote with a newline in it."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() or ch == " " else ch.encode("unicode_escape").decode("ascii")
                   for ch in text)


class ProblemError(GbeError, ValueError):
    """A `Problem` that cannot be solved as stated: the `key` names the offending field."""

    def __init__(self, key: str, reason: str):
        self.key = one_line(key)
        self.reason = one_line(reason)
        super().__init__(f"{self.key}: {self.reason}")


class MemoryBudgetError(ProblemError):
    """A solve that would not fit on the chosen device; raised before anything is allocated."""

    def __init__(self, needed_bytes: int, available_bytes: int, device: str, what: str = "grid"):
        self.needed_bytes = int(needed_bytes)
        self.available_bytes = int(available_bytes)
        self.device = device
        super().__init__(
            what,
            f"needs {format_bytes(needed_bytes)} on {device} but only "
            f"{format_bytes(available_bytes)} is available; use fewer grid points or inputs",
        )


class SceneError(GbeError, ValueError):
    """A scene file that is malformed: `path`, `key` (dotted, e.g. `obstacles.spheres[2].radius`) and why."""

    def __init__(self, path: str, key: str, reason: str):
        self.path = one_line(path)
        self.key = one_line(key)
        self.reason = one_line(reason)
        where = f"{self.path}: {self.key}" if self.key else self.path
        super().__init__(f"{where}: {self.reason}")


class ResultError(GbeError, ValueError):
    """A result file that cannot be read back (missing keys, wrong shapes)."""

    def __init__(self, message: str):
        super().__init__(one_line(message))


def format_bytes(n: float) -> str:
    """Human-readable size: 1.5 GiB, 12.0 MiB, 640 B."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024.0 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024.0
    return f"{n:.1f} TiB"
