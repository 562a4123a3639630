"""The file that tells a fleet host which robots to run: rounds, rosters, parties.

``robethichor fleet SPEC.json`` reads it. One object::

    {"robots": [{"name": "R1", "resource": "lift-1", "round": "r1",
                 "roster": {"R1": 0.0, "R2": 1.5}, "hold": 0.02,
                 "identity": "keys/R1.key", "trust": "trust/",
                 "party": {"weights": {"<term>": 3, ...},
                           "conditions": [["<term>", 1, true], ...]}}, ...]}

A robot's party holds its user's graded weights and true conditions
(``[term, disclosure order, disclosable]``): what its Ethics Manager derives
from the ontologies. ``identity`` is the robot's key file and ``trust`` the
trust folder, as ``robethichor identity new`` makes them and the agent takes
them (``--identity``, ``--trust``); paths are relative to the spec file.
``"insecure": true`` instead sends unsigned messages.
``zenoh`` adds Zenoh configuration for the robot's session, e.g. its
``transport/auth/usrpwd/user`` and ``.../password`` for routers that check
them (``robethichor router --users``, ``--acl``). The file
is local input to the host process, like a profile; it is never sent anywhere.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from robethichor._errors import InputError
from robethichor._model import GradedSet, StatusCondition
from robethichor.negotiation import Party
from robethichor.transport import Identity, TrustStore

from ._signing import FleetSigner
from ._zenoh import RobotSpec

__all__ = ["dump_spec", "load_spec"]

_NAME_CHARS = set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.-")


def _name(value: Any, what: str, source: Path) -> str:
    if not isinstance(value, str) or not 1 <= len(value) <= 64 or set(value) - _NAME_CHARS:
        raise InputError(f"{what} must match [A-Za-z0-9_.-]{{1,64}}, got {value!r}",
                         source=source)
    return value


def _party(name: str, data: Any, source: Path) -> Party:
    try:
        weights = {str(k): int(v) for k, v in data["weights"].items()}
        conditions = [StatusCondition(str(t), int(o), disclosable=bool(d))
                      for t, o, d in data["conditions"]]
    except (KeyError, TypeError, ValueError, AttributeError):
        raise InputError(f"robot {name}: party must hold 'weights' (term -> integer) and "
                         "'conditions' ([term, order, disclosable] each)", source=source) \
            from None
    return Party(name, GradedSet(weights), conditions)


def _signer(name: str, entry: dict[str, Any], source: Path,
            stores: dict[str, TrustStore]) -> FleetSigner | None:
    """The robot's signer from ``identity`` + ``trust``; ``None`` if the spec says insecure."""
    if entry.get("insecure") is True and "identity" not in entry:
        return None
    identity, trust = entry.get("identity"), entry.get("trust")
    if not isinstance(identity, str) or not isinstance(trust, str):
        raise InputError(f"robot {name}: give 'identity' (its key file) and 'trust' (the "
                         "trust folder), or \"insecure\": true", source=source)
    base = source.parent
    folder = str((base / trust).resolve())
    if folder not in stores:
        stores[folder] = TrustStore.load(Path(folder))
    return FleetSigner(Identity.load(base / identity, name=name), stores[folder])


def _zenoh_options(name: str, value: Any, source: Path) -> dict[str, Any]:
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise InputError(f"robot {name}: 'zenoh' must map Zenoh configuration paths to "
                         "values", source=source)
    return dict(value)


def load_spec(path: Path | str) -> list[RobotSpec]:
    """The robots of a spec file, checked; bad input names the file and the robot."""
    source = Path(path)
    if not source.is_file():
        raise InputError("no such fleet spec file", source=source)
    try:
        data = json.loads(source.read_text(encoding="utf-8"))
        robots = data["robots"]
        if not isinstance(robots, list) or not robots:
            raise TypeError
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError):
        raise InputError("a fleet spec is a JSON object with a non-empty 'robots' list",
                         source=source) from None
    specs = []
    stores: dict[str, TrustStore] = {}
    for entry in robots:
        if not isinstance(entry, dict):
            raise InputError("every robot must be a JSON object", source=source)
        name = _name(entry.get("name"), "a robot's name", source)
        roster = entry.get("roster")
        if not isinstance(roster, dict) or name not in roster or len(roster) < 2 or not all(
                isinstance(t, int | float) and not isinstance(t, bool) and math.isfinite(t)
                for t in roster.values()):
            raise InputError(f"robot {name}: 'roster' must map at least two robot names, its "
                             "own included, to arrival times (finite numbers)", source=source)
        for member in roster:
            _name(member, f"robot {name}: a roster name", source)
        hold = entry.get("hold", 0.02)
        if not isinstance(hold, int | float) or isinstance(hold, bool) or not 0 <= hold <= 3600:
            raise InputError(f"robot {name}: 'hold' must be seconds in [0, 3600]",
                             source=source)
        specs.append(RobotSpec(
            signer=_signer(name, entry, source, stores),
            name=name, party=_party(name, entry.get("party"), source),
            resource=_name(entry.get("resource"), f"robot {name}: 'resource'", source),
            round_id=_name(entry.get("round"), f"robot {name}: 'round'", source),
            roster={str(k): float(v) for k, v in roster.items()}, hold=float(hold),
            crash_when_holding=bool(entry.get("crash_when_holding", False)),
            zenoh=_zenoh_options(name, entry.get("zenoh", {}), source),
        ))
    return specs


def dump_spec(specs: Iterable[RobotSpec], *, keys: Mapping[str, Path] | None = None,
              trust: Path | None = None) -> dict[str, Any]:
    """The JSON object ``load_spec`` reads back.

    ``keys`` maps robot names to their key files and ``trust`` names the trust
    folder; without them every robot is written ``"insecure": true``.
    """
    robots = []
    for s in specs:
        entry: dict[str, Any] = {
            "name": s.name, "resource": s.resource, "round": s.round_id,
            "roster": dict(s.roster), "hold": s.hold, "crash_when_holding": s.crash_when_holding,
            "zenoh": dict(s.zenoh),
            "party": {"weights": dict(s.party.graded.weights),
                      "conditions": [[c.term, c.order, c.disclosable]
                                     for c in s.party.conditions]},
        }
        if keys is not None and trust is not None and s.name in keys:
            entry["identity"] = str(keys[s.name])
            entry["trust"] = str(trust)
        else:
            entry["insecure"] = True
        robots.append(entry)
    return {"robots": robots}
