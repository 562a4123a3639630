"""The app's words: one catalogue (``catalog.json``) with every string in every language.

Templates never hold prose: they call ``t(key, **values)``. A language is
added by adding its code to every entry (``tests/app/test_app_units.py``
checks that no entry misses one). Ontology labels come from the ontology in
the requested language when it has one, else in English.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

__all__ = ["DEFAULT_LANGUAGE", "LANGUAGES", "catalog", "choose_language", "translate"]

#: Language code -> its name in that language (what the language menu shows).
LANGUAGES = {"en": "English", "it": "Italiano"}
DEFAULT_LANGUAGE = "en"


@lru_cache(maxsize=1)
def catalog() -> dict[str, dict[str, str]]:
    """Message key -> language -> text."""
    path = Path(__file__).with_name("catalog.json")
    loaded: dict[str, dict[str, str]] = json.loads(path.read_text(encoding="utf-8"))
    return loaded


def translate(key: str, lang: str, /, **values: object) -> str:
    """The text of ``key`` in ``lang`` (English when missing), formatted with ``values``."""
    entry = catalog()[key]
    text = entry.get(lang) or entry[DEFAULT_LANGUAGE]
    return text.format(**values) if values else text


def choose_language(preferred: str | None, accept_language: str | None) -> str:
    """The session's choice, else the best match of the browser's Accept-Language."""
    if preferred in LANGUAGES:
        return preferred
    ranked: list[tuple[float, str]] = []
    for part in (accept_language or "").split(","):
        tag, _, params = part.strip().partition(";")
        quality = 1.0
        if params.strip().startswith("q="):
            try:
                quality = float(params.strip()[2:])
            except ValueError:
                quality = 0.0
        ranked.append((quality, tag.strip().lower().split("-")[0]))
    for _, code in sorted(ranked, key=lambda x: -x[0]):
        if code in LANGUAGES:
            return code
    return DEFAULT_LANGUAGE
