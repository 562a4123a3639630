"""The mandatory items of an IATA Bar Coded Boarding Pass (BCBP, Resolution 792).

A boarding pass bar code is a fixed-width text: format ``M``, the number of
legs, the passenger's name, the booking reference, origin and destination
airports, carrier, flight number and the flight's date as a day of the year.
It carries no gate and no times, so the trip screen uses it to name the
flight and fill in the date; the user adds the times from the departure
board. Only the first leg's mandatory items are read; the rest is ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import date, timedelta

__all__ = ["BoardingPass", "BoardingPassError", "parse_bcbp"]


class BoardingPassError(ValueError):
    """The text is not a BCBP; the message says which item is wrong."""


@dataclass(frozen=True)
class BoardingPass:
    passenger: str
    booking: str
    origin: str
    destination: str
    carrier: str
    flight: str
    date: date
    compartment: str
    seat: str


def _flight_date(day_of_year: int, today: date) -> date:
    """The date with that day of the year closest to ``today`` (passes are used near their date)."""
    candidates = []
    for year in (today.year - 1, today.year, today.year + 1):
        first = date(year, 1, 1)
        moment = first + timedelta(days=day_of_year - 1)
        if moment.year == year:
            candidates.append(moment)
    return min(candidates, key=lambda d: abs((d - today).days))


def parse_bcbp(text: str, *, today: date | None = None) -> BoardingPass:
    """The first leg of the boarding pass ``text``; ``BoardingPassError`` when it is not one."""
    raw = text.strip("\r\n")
    if len(raw) < 58:
        raise BoardingPassError(f"it has {len(raw)} characters, a boarding pass has at least 58")
    if raw[0] != "M":
        raise BoardingPassError(f"it starts with {raw[0]!r}, a boarding pass with 'M'")
    if not raw[1].isdigit() or raw[1] == "0":
        raise BoardingPassError(f"the number of legs is {raw[1]!r}")
    day = raw[44:47]
    if not day.isdigit() or not 1 <= int(day) <= 366:
        raise BoardingPassError(f"the day of the flight is {day!r}, expected 001 to 366")
    origin, destination = raw[30:33].strip(), raw[33:36].strip()
    if not (origin.isalpha() and destination.isalpha()):
        raise BoardingPassError(f"the airports are {origin!r} and {destination!r}")
    flight = raw[39:44].strip().lstrip("0") or "0"
    return BoardingPass(
        passenger=" ".join(raw[2:22].split()).replace("/", " "),
        booking=raw[23:30].strip(),
        origin=origin,
        destination=destination,
        carrier=raw[36:39].strip(),
        flight=flight,
        date=_flight_date(int(day), today or date.today()),
        compartment=raw[47],
        seat=raw[48:52].strip().lstrip("0"),
    )
