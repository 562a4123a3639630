"""Find the personas, profiles, statuses and contexts of an experiment directory.

The paper's replication package lays its files out by convention, not by a
manifest, so the experiments find them by their names. Two layouts exist:

* the EQ1/EQ2 scenarios (``simulation/``): ``<context>/context.json``,
  ``personas/<X>/ethic_profiles.json`` and ``personas/<X>/user_status_<context>.json``,
  plus the domain pair ``disposition_activation.json`` + ``ethical_implications.json``
  at the root; the same layout in Turtle (``.ttl``) or JSON-LD (``.jsonld``) works too,
  and without the domain pair the bundled ontologies are the domain;
* the EQ3 grid (``scalability/``): ``ethic_profiles_<n>-<i>.json`` and
  ``user_status_<n>_<p>-<i>.json`` anywhere below the root (by convention
  ``<n>/profiles/`` and ``<n>/statuses/<p>/``), a root ``context.json`` and the
  domain pair.

Finding files is separate from loading them so that a bad directory fails
before any SHACL run, with a message that names the file that is missing.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from robethichor._errors import InputError

__all__ = [
    "DOMAIN_FILES",
    "PersonaFiles",
    "ScalabilityConfig",
    "ScalabilityLayout",
    "SimulationLayout",
    "find_scalability",
    "find_simulation",
]

#: The paper's JSON domain: which dispositions a condition activates, which a task implicates.
DOMAIN_FILES = ("disposition_activation.json", "ethical_implications.json")

#: Accepted file extensions, in the order a name is looked up when several exist.
_EXTENSIONS = (".ttl", ".jsonld", ".json")

_PROFILE_RE = re.compile(r"^ethic_profiles_(\d+)-(\d+)\.(?:ttl|jsonld|json)$")
_STATUS_RE = re.compile(r"^user_status_(\d+)_(\d+)-(\d+)\.(?:ttl|jsonld|json)$")


def _natural_key(name: str) -> tuple[object, ...]:
    """Sort ``A2`` before ``A10``: persona names may carry numbers."""
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name))


def _find(folder: Path, stem: str) -> Path | None:
    """The file ``folder/stem.<ext>`` for the first accepted extension that exists."""
    for ext in _EXTENSIONS:
        candidate = folder / f"{stem}{ext}"
        if candidate.is_file():
            return candidate
    return None


def _domain_paths(root: Path) -> tuple[Path, ...] | None:
    """The root's JSON domain pair, or ``None`` (bundled ontologies) when neither file exists."""
    present = [root / name for name in DOMAIN_FILES if (root / name).is_file()]
    if not present:
        return None
    if len(present) != len(DOMAIN_FILES):
        missing = next(name for name in DOMAIN_FILES if not (root / name).is_file())
        raise InputError(
            f"found {present[0].name} but not {missing}: the paper's JSON domain needs both",
            source=root / missing,
        )
    return tuple(present)


def _check_dir(root: Path) -> Path:
    if not root.exists():
        raise InputError("no such directory", source=root)
    if not root.is_dir():
        raise InputError("not a directory", source=root)
    return root


@dataclass(frozen=True)
class PersonaFiles:
    """One persona's ethical profile and its status per context name."""

    name: str
    profile: Path
    statuses: dict[str, Path] = field(default_factory=dict)


@dataclass(frozen=True)
class SimulationLayout:
    """The files of an EQ1/EQ2 scenario directory.

    ``domain`` is ``None`` when the bundled ontologies are the domain (the Turtle
    layout), otherwise the JSON pair to pass to ``load_domain``.
    """

    root: Path
    domain: tuple[Path, ...] | None
    contexts: dict[str, Path]
    personas: tuple[PersonaFiles, ...]

    def persona_names(self) -> tuple[str, ...]:
        return tuple(persona.name for persona in self.personas)


def find_simulation(root: Path | str) -> SimulationLayout:
    """Find the contexts and personas of a scenario directory laid out like ``simulation/``.

    A context is a sub-folder (other than ``personas``) holding ``context.*``;
    a persona is a sub-folder of ``personas`` holding ``ethic_profiles.*``.
    """
    root = _check_dir(Path(root))
    domain = _domain_paths(root)
    contexts: dict[str, Path] = {}
    for child in sorted(root.iterdir(), key=lambda p: _natural_key(p.name)):
        if child.is_dir() and child.name != "personas":
            found = _find(child, "context")
            if found is not None:
                contexts[child.name] = found
    if not contexts:
        raise InputError(
            "no context found: expected <context>/context.ttl or <context>/context.json",
            source=root,
        )
    personas_dir = root / "personas"
    if not personas_dir.is_dir():
        raise InputError("no personas folder: expected personas/<X>/ethic_profiles.*", source=root)
    personas: list[PersonaFiles] = []
    for child in sorted(personas_dir.iterdir(), key=lambda p: _natural_key(p.name)):
        if not child.is_dir():
            continue
        profile = _find(child, "ethic_profiles")
        if profile is None:
            continue
        statuses = {
            name: status
            for name in contexts
            if (status := _find(child, f"user_status_{name}")) is not None
        }
        personas.append(PersonaFiles(child.name, profile, statuses))
    if len(personas) < 2:
        raise InputError(
            f"found {len(personas)} persona(s) with an ethic_profiles file; "
            "a negotiation needs two",
            source=personas_dir,
        )
    return SimulationLayout(root, domain, contexts, tuple(personas))


@dataclass(frozen=True)
class ScalabilityConfig:
    """One (dispositions, percent) configuration: user index → profile and status files."""

    dispositions: int
    percent_active: int
    profiles: dict[int, Path]
    statuses: dict[int, Path]

    @property
    def users(self) -> tuple[int, ...]:
        return tuple(sorted(self.statuses))


@dataclass(frozen=True)
class ScalabilityLayout:
    """The files of an EQ3 directory, one entry per configuration, sorted by (n, p)."""

    root: Path
    domain: tuple[Path, ...] | None
    context: Path
    configs: tuple[ScalabilityConfig, ...]


def find_scalability(
    root: Path | str,
    *,
    dispositions: Iterable[int] | None = None,
    percents: Iterable[int] | None = None,
) -> ScalabilityLayout:
    """Find the profiles and statuses of a grid laid out like ``scalability/``.

    ``dispositions`` and ``percents`` restrict the grid; asking for a value the
    directory has no file for is an error, so a typo does not silently run
    nothing. A status whose user has no profile is an error too.
    """
    root = _check_dir(Path(root))
    context = _find(root, "context")
    if context is None:
        raise InputError("no context file: expected context.json (or .ttl) at the root",
                         source=root)
    domain = _domain_paths(root)
    profiles: dict[int, dict[int, Path]] = {}
    statuses: dict[tuple[int, int], dict[int, Path]] = {}
    for path in sorted(root.rglob("*")):
        if (match := _PROFILE_RE.match(path.name)) is not None:
            n, i = int(match[1]), int(match[2])
            _put(profiles.setdefault(n, {}), i, path)
        elif (match := _STATUS_RE.match(path.name)) is not None:
            n, p, i = int(match[1]), int(match[2]), int(match[3])
            _put(statuses.setdefault((n, p), {}), i, path)
    if not profiles:
        raise InputError("no profiles found: expected files named ethic_profiles_<n>-<i>.json",
                         source=root)
    wanted_n = sorted(set(dispositions)) if dispositions else None
    wanted_p = sorted(set(percents)) if percents else None
    for n in wanted_n or ():
        if n not in profiles:
            raise InputError(f"no profiles for {n} dispositions (have {sorted(profiles)})",
                             source=root, term=str(n))
    available_p = sorted({p for (n, p) in statuses if wanted_n is None or n in wanted_n})
    for p in wanted_p or ():
        if p not in available_p:
            raise InputError(f"no statuses with {p}% active conditions (have {available_p})",
                             source=root, term=str(p))
    configs: list[ScalabilityConfig] = []
    for (n, p), by_user in sorted(statuses.items()):
        if wanted_n is not None and n not in wanted_n:
            continue
        if wanted_p is not None and p not in wanted_p:
            continue
        for i, status in by_user.items():
            if i not in profiles.get(n, {}):
                raise InputError(
                    f"no profile ethic_profiles_{n}-{i} for this status", source=status
                )
        config_profiles = {i: profiles[n][i] for i in by_user}
        configs.append(ScalabilityConfig(n, p, config_profiles, dict(sorted(by_user.items()))))
    if not configs:
        raise InputError("no statuses found: expected files named user_status_<n>_<p>-<i>.json",
                         source=root)
    return ScalabilityLayout(root, domain, context, tuple(configs))


def _put(by_index: dict[int, Path], index: int, path: Path) -> None:
    """Record ``path`` under ``index``; two files for one user (json and ttl) are ambiguous."""
    if index in by_index:
        raise InputError(f"two files for the same user: {by_index[index]} and {path.name}",
                         source=path)
    by_index[index] = path
