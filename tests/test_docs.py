"""The documentation that is generated from the code is not stale."""

from __future__ import annotations

from pathlib import Path

from htnn.parameters import field_docs, markdown, parameter_groups

REPO = Path(__file__).resolve().parents[1]


def test_parameters_page_matches_the_dataclasses() -> None:
    page = REPO / "docs" / "parameters.md"
    assert page.read_text() == markdown(), "docs/parameters.md is stale: run htnn params --markdown > it"


def test_every_parameter_has_a_meaning() -> None:
    missing = [p.name for _, _, params in parameter_groups() for p in params if not p.doc]
    assert missing == []


def test_field_docs_reads_an_attributes_section() -> None:
    class Example:
        """Something.

        Attributes:
            alpha: the first, which goes on
                over two lines.
            beta, gamma: two at once.
        """

    assert field_docs(Example) == {
        "alpha": "the first, which goes on over two lines.",
        "beta": "two at once.",
        "gamma": "two at once.",
    }
