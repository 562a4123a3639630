"""The questionnaire's items and their words, per robot (kept on its ``Kit``).

Apart from the questionnaire's screen (``_asking``) so that the ``Kit`` that
holds one imports no route module: the routes depend on the kit, never the
other way round.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property

from ._catalog import translate
from ._questionnaire import Answer, Model, grades
from ._terms import DomainTerms

__all__ = ["Dilemmas"]


class Dilemmas:
    """The questionnaire's items (dispositions a condition activates) and their words."""

    def __init__(self, terms: DomainTerms) -> None:
        self.terms = terms

    @cached_property
    def activators(self) -> dict[str, list[str]]:
        """Disposition -> the conditions that activate it through a default contended task."""
        domain = self.terms.domain
        out: dict[str, set[str]] = {}
        for task in domain.default_tasks:
            for condition, _, disposition, _ in domain.activation_paths.get(str(task), ()):
                out.setdefault(disposition, set()).add(condition)
        return {d: sorted(c) for d, c in out.items()}

    @cached_property
    def items(self) -> tuple[int, ...]:
        """Indices (in ``terms.dispositions``) of the dispositions a question can be about."""
        return tuple(i for i, d in enumerate(self.terms.dispositions) if d in self.activators)

    def model(self) -> Model:
        return Model(len(self.items), self.terms.scale)

    def who(self, item: int, lang: str) -> str:
        """A person for whom disposition ``item`` counts, in the domain's words."""
        disposition = self.terms.dispositions[self.items[item]]
        labels = [self.terms.label(c, lang) for c in self.activators[disposition]]
        return min(labels, key=lambda text: (len(text), text))

    def person(self, side: Sequence[int], lang: str) -> str:
        return translate("ask.person", lang, who=" · ".join(self.who(i, lang) for i in side))

    def draft(self, answers: Sequence[Answer]) -> dict[int, int]:
        """Disposition index -> fitted grade (items only; the others stay unsorted)."""
        fitted = grades(self.model(), answers)
        return {self.items[i]: g for i, g in enumerate(fitted)}
