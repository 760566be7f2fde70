"""The ``fleet`` section of an instance (docs/design.md §14.1): its spec and its parser.

Without a ``fleet`` section an instance is the paper's problem: open paths, one sum of lengths.
With one, each UAV flies up to ``sorties`` *sorties* (one battery each), ``turnaround`` seconds
apart, within ``endurance`` seconds (less a ``reserve`` every sortie lands with) and/or
``max_length`` metres each, from a launch site and (with ``return``) back to it, and the
objective may be the *makespan*.  ``launch`` is one
``[x, y]`` shared by every UAV or one per UAV (frame metres); it fixes the UAV's flight-graph
component and replaces ``starts`` (an instance may not give both).  How the section is flown
(flight times, where sorties take off and land) is :mod:`tcover.model.fleet`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from tcover.errors import InputError
from tcover.formats.validate import check_keys, integer, number, pair, type_name

#: Objectives a fleet may ask for.
OBJECTIVES = ("length", "makespan")
#: Fastest speed accepted, m/s (any real UAV is slower).
MAX_SPEED = 200.0
#: Longest time accepted for endurance, turnaround and capture, s (a week).
MAX_SECONDS = 7 * 86400.0
#: Longest sortie accepted, m.
MAX_LENGTH = 1e8
#: Most sorties per UAV.
MAX_SORTIES = 1000


@dataclass(frozen=True)
class Speeds:
    """Horizontal ``cruise``, vertical ``climb`` and ``descent`` speeds (m/s) and the
    ``capture`` time per viewpoint (s)."""

    cruise: float = 12.0
    climb: float = 3.0
    descent: float = 2.0
    capture: float = 0.0


@dataclass(frozen=True)
class Fleet:
    """The ``fleet`` section (module docstring).

    Attributes
    ----------
    speed
        The UAVs' speeds.
    launch
        The launch sites as given, metres: one ``(x, y)`` per UAV, or a single one shared by
        all (``shared_launch``); ``None`` without.  :meth:`launch_sites` gives one per UAV.
    shared_launch
        Whether the file gave one site for all.
    return_to_launch
        ``return``: every sortie lands where it took off (closed tours).
    endurance
        Seconds of flight time per sortie, or ``None``.
    reserve
        Seconds of endurance every sortie lands with (0 without); :attr:`flight_limit` is what
        is left to fly.
    max_length
        Metres of flight per sortie, or ``None``.
    sorties
        Most sorties per UAV.
    turnaround
        Seconds between two sorties of a UAV.
    objective
        ``"length"`` (sum over all sorties, the paper's) or ``"makespan"``.
    """

    speed: Speeds = field(default_factory=Speeds)
    launch: tuple[tuple[float, float], ...] | None = None
    shared_launch: bool = False
    return_to_launch: bool = False
    endurance: float | None = None
    reserve: float = 0.0
    max_length: float | None = None
    sorties: int = 1
    turnaround: float = 0.0
    objective: str = "length"

    def launch_sites(self, uavs: int) -> tuple[tuple[float, float], ...] | None:
        """One launch site per UAV for ``uavs`` UAVs (``None`` without launch sites).

        Raises
        ------
        InputError
            If the file gives one site per UAV for another number of UAVs.
        """
        if self.launch is None:
            return None
        if self.shared_launch:
            return self.launch * uavs
        if len(self.launch) != uavs:
            raise InputError("fleet.launch", f"has {len(self.launch)} sites but the plan is for "
                             f"{uavs} UAVs (one [x, y] per UAV, or a single [x, y] shared by all)")
        return self.launch

    @property
    def flight_limit(self) -> float | None:
        """Seconds a sortie may fly: ``endurance`` less ``reserve`` (``None`` without an
        endurance).  With no reserve it is the endurance itself, to the last bit."""
        return None if self.endurance is None else self.endurance - self.reserve

    @property
    def limited(self) -> bool:
        """Whether a sortie has a limit (endurance or length)."""
        return self.endurance is not None or self.max_length is not None

    def describe(self) -> str:
        """One line for ``tcover info`` and ``tcover solve``."""
        parts = [f"cruise {self.speed.cruise:g} m/s"]
        if self.launch is not None:
            parts.append("a shared launch site" if self.shared_launch
                         else f"{len(self.launch)} launch sites")
        parts.append("return" if self.return_to_launch else "open paths")
        if self.endurance is not None:
            parts.append(f"endurance {self.endurance:g} s" + (
                f" less a {self.reserve:g} s reserve" if self.reserve else ""))
        if self.max_length is not None:
            parts.append(f"max {self.max_length:g} m per sortie")
        parts.append("one sortie per UAV" if self.sorties == 1 else
                     f"up to {self.sorties} sorties, {self.turnaround:g} s apart")
        parts.append(f"objective {self.objective}")
        return ", ".join(parts)


def _parse_speeds(obj: Any) -> Speeds:
    where = "fleet.speed"
    check_keys(obj, where, ("cruise", "climb", "descent", "capture"))
    d = Speeds()
    fast = {"positive": True, "maximum": MAX_SPEED, "unit": "m/s"}
    return Speeds(cruise=number(obj, "cruise", where, d.cruise, **fast),
                  climb=number(obj, "climb", where, d.climb, **fast),
                  descent=number(obj, "descent", where, d.descent, **fast),
                  capture=number(obj, "capture", where, d.capture, nonnegative=True,
                                 maximum=MAX_SECONDS, unit="s"))


def _parse_launch(value: Any, uavs: int, position: dict) -> tuple[tuple, bool]:
    where = "fleet.launch"
    if not isinstance(value, list) or not value:
        raise InputError(where, f"must be one [x, y] shared by all UAVs or a list of one [x, y] "
                         f"per UAV, not {type_name(value)}")
    if not isinstance(value[0], list):
        return (pair(value, where, **position),), True
    if len(value) != uavs:
        raise InputError(where, f"has {len(value)} sites but uavs is {uavs} (one [x, y] per "
                         "UAV, or a single [x, y] shared by all)")
    return tuple(pair(item, f"{where}[{k}]", **position) for k, item in enumerate(value)), False


def _parse_reserve(obj: dict, endurance: float | None) -> float:
    reserve = number(obj, "reserve", "fleet", 0.0, nonnegative=True, maximum=MAX_SECONDS,
                     unit="s")
    if reserve and endurance is None:
        raise InputError("fleet.reserve", "is endurance kept in hand, so it needs "
                         "fleet.endurance")
    if reserve and reserve >= endurance:
        raise InputError("fleet.reserve", f"{reserve:g} s leaves nothing of fleet.endurance "
                         f"{endurance:g} s to fly (it must be less)")
    return reserve


def parse_fleet(obj: Any, uavs: int, position: dict | None = None) -> Fleet:
    """The ``fleet`` section of an instance for ``uavs`` UAVs.

    ``position`` holds the range keywords (``minimum``, ``maximum``, ``unit``) positions must
    meet.

    Raises
    ------
    InputError
        Naming the key: an unknown key, a non-positive speed or limit, ``sorties < 1``, an
        unknown ``objective``, the wrong number of launch sites, a value beyond its range.
    """
    where = "fleet"
    check_keys(obj, where, ("speed", "launch", "return", "endurance", "reserve", "max_length",
                            "sorties", "turnaround", "objective"))
    launch, shared = (None, False) if obj.get("launch") is None else \
        _parse_launch(obj["launch"], uavs, position or {})
    back = obj.get("return", False)
    if not isinstance(back, bool):
        raise InputError("fleet.return", f"must be true or false, not {type_name(back)}")
    objective = obj.get("objective", "length")
    if objective not in OBJECTIVES:
        raise InputError("fleet.objective", f"must be one of {', '.join(OBJECTIVES)}, not "
                         f"{objective!r}")
    endurance = number(obj, "endurance", where, None, positive=True, nullable=True,
                       maximum=MAX_SECONDS, unit="s")
    return Fleet(
        speed=_parse_speeds(obj.get("speed", {})),
        launch=launch, shared_launch=shared, return_to_launch=back, endurance=endurance,
        reserve=_parse_reserve(obj, endurance),
        max_length=number(obj, "max_length", where, None, positive=True, nullable=True,
                          maximum=MAX_LENGTH, unit="m"),
        sorties=integer(obj, "sorties", where, 1, minimum=1, maximum=MAX_SORTIES),
        turnaround=number(obj, "turnaround", where, 0.0, nonnegative=True, maximum=MAX_SECONDS,
                          unit="s"),
        objective=objective)


def fleet_to_dict(fleet: Fleet) -> dict:
    """The JSON object of a fleet section, every key written out (``reserve`` only when
    stated, so that files written before it are written the same)."""
    s = fleet.speed
    launch = None if fleet.launch is None else (
        list(fleet.launch[0]) if fleet.shared_launch else [list(p) for p in fleet.launch])
    return {"speed": {"cruise": s.cruise, "climb": s.climb, "descent": s.descent,
                      "capture": s.capture},
            "launch": launch, "return": fleet.return_to_launch, "endurance": fleet.endurance,
            "max_length": fleet.max_length, "sorties": fleet.sorties,
            "turnaround": fleet.turnaround, "objective": fleet.objective,
            **({"reserve": fleet.reserve} if fleet.reserve else {})}
