"""The fault spec shared by ``arm emulator --faults`` and ``arm run --emulator-faults``.

Comma-separated, seeded so a failing test repeats:

- ``drop=P``        ignore a fraction P (0..1) of instruction packets
- ``corrupt=P``     flip one bit in a fraction P of replies
- ``late=P``        hold back a fraction P of replies until the next instruction packet comes:
                    a reply the host gave up waiting for, which it then finds before the answer
                    to what it asks next (a stalled servo process, a bus adapter that held it)
- ``silence=ID@T``  servo ID stops answering T after start
- ``overload=ID@T`` servo ID reports an overload and drops torque at T
- ``overheat=ID@T`` the same with the overheating bit
- ``unplug@T``      the port goes away at T
- ``seed=N``        the random seed (default 0)

A time T is seconds, as a bare number or with a unit as the language writes times: ``2.5``,
``2.5s``, ``2.5 s`` or ``300ms``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from ..errors import UsageError


@dataclass(frozen=True)
class FaultSpec:
    drop: float = 0.0
    corrupt: float = 0.0
    late: float = 0.0
    silence: tuple[tuple[int, float], ...] = ()
    overload: tuple[tuple[int, float], ...] = ()
    overheat: tuple[tuple[int, float], ...] = ()
    unplug_at: float | None = None
    seed: int = 0
    text: str = field(default="", compare=False)

    @property
    def any(self) -> bool:
        return bool(self.drop or self.corrupt or self.late or self.silence or self.overload or self.overheat
                    or self.unplug_at is not None)


_TIME = r"(\d+(?:\.\d*)?|\.\d+)\s*(s|ms)?"
_ID_AT = re.compile(rf"^(\d{{1,3}})@{_TIME}$")
_AT = re.compile(rf"^{_TIME}$")
_NUMBER = re.compile(r"^(\d+(?:\.\d*)?|\.\d+)$")


def _seconds(number: str, unit: str | None) -> float:
    return float(number) / (1000.0 if unit == "ms" else 1.0)


def parse_faults(text: str | None, ids=None) -> FaultSpec:
    """Parse a fault spec; a bad one raises ``UsageError`` naming the part and the form expected.
    With ``ids`` (the chain's servo IDs), a fault of a servo not in it is bad usage too."""
    if not text:
        return FaultSpec()
    values: dict = {"silence": [], "overload": [], "overheat": []}
    for part in (s.strip() for s in text.split(",")):
        if not part:
            continue
        key = "unplug_at" if part.startswith("unplug@") else part.partition("=")[0]
        if key in values and key not in ("silence", "overload", "overheat"):
            raise UsageError(f"bad fault {part!r}: {key.removesuffix('_at')} is given twice",
                             help="give each of drop, corrupt, late, unplug and seed once")
        if part.startswith("unplug@"):
            m = _AT.match(part[len("unplug@"):])
            if not m:
                raise UsageError(f"bad fault {part!r}", help="write unplug@TIME, e.g. unplug@2.5s or unplug@300ms")
            values["unplug_at"] = _seconds(m.group(1), m.group(2))
            continue
        key, sep, value = part.partition("=")
        if not sep:
            raise UsageError(f"bad fault {part!r}", help=_HELP)
        if key in ("drop", "corrupt", "late"):
            if not _NUMBER.match(value) or not 0 <= float(value) <= 1:
                raise UsageError(f"bad fault {part!r}: {key} takes a fraction from 0 to 1", help=_HELP)
            values[key] = float(value)
        elif key in ("silence", "overload", "overheat"):
            m = _ID_AT.match(value)
            if not m or int(m.group(1)) > 252:
                raise UsageError(f"bad fault {part!r}: write {key}=ID@TIME, e.g. {key}=12@1.5s", help=_HELP)
            if ids is not None and int(m.group(1)) not in ids:
                raise UsageError(f"bad fault {part!r}: there is no servo {m.group(1)} in the chain",
                                 help="its servos are " + ", ".join(str(i) for i in ids))
            values[key].append((int(m.group(1)), _seconds(m.group(2), m.group(3))))
        elif key == "seed":
            if not value.isdigit():
                raise UsageError(f"bad fault {part!r}: seed takes a whole number", help=_HELP)
            values["seed"] = int(value)
        else:
            raise UsageError(f"unknown fault {key!r}", help=_HELP)
    for key in ("silence", "overload", "overheat"):
        values[key] = tuple(values[key])
    return FaultSpec(text=text, **values)


_HELP = ("faults: drop=P, corrupt=P, late=P, silence=ID@T, overload=ID@T, overheat=ID@T, unplug@T, seed=N "
         "(T in s or ms, e.g. 1.5s or 300ms)")
