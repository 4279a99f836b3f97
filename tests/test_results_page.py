"""docs/results.md: its notes are the ones formatted from the committed tables, and every number
in them comes from a table, a published value or a named method constant, never typed by hand."""

import math
import random
import re
from pathlib import Path

import pytest

from cosim import force_loop, reproduce
from cosim.reproduce import STUDIES, read_tables, study_notes

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
PAGE = RESULTS.with_suffix(".md")

#: a number standing alone (not part of a word, a unit power like ^2, or a decimal's tail)
NUMBER = re.compile(r"(?<![\w.^])\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w])")
#: names that hold digits but are no quantity
NAMES = ("ISO 2631-1", "ISO 8608", "ISO 3888-2", "3-sigma", "-3 dB", "case 1")


def _numbers(text: str) -> list[float]:
    """The numbers of prose ``text``, leaving out code spans, links and ``NAMES``."""
    text = re.sub(r"`[^`]*`", " ", text)
    text = re.sub(r"\[[^\]]*\]\([^)]*\)", " ", text)
    for name in NAMES:
        text = text.replace(name, " ")
    return [float(m) for m in NUMBER.findall(text)]


def _perturbed(tables: dict, seed: int) -> dict:
    """``tables`` with every number scaled by its own random factor in [1.5, 2.5]."""
    rng = random.Random(seed)
    return {
        name: [
            {k: v * rng.uniform(1.5, 2.5) if isinstance(v, float) else v for k, v in row.items()}
            for row in rows
        ]
        for name, rows in tables.items()
    }


def _allowed(tables: dict) -> set[float]:
    """Numbers a note may quote unchanged: those written in the tables' headers and text cells,
    the published values and the method constants the notes name, and 0 and 1 (thresholds)."""
    allowed = {0.0, 1.0, 100 * reproduce.SETTLING_BAND, reproduce.LAST_BUMP_E}
    allowed |= {reproduce.FORCE_LIMIT_C, reproduce.PEAK_FORCE_STEP_C, reproduce._A_CHATTER_HZ}
    allowed |= {force_loop.DEMAND_RMS_N, force_loop.TRACKING_BAND_HZ, *force_loop.DEMAND_BAND_HZ}
    allowed |= {value for value, _ in reproduce._D_PUBLISHED.values()}
    allowed |= {v for state in reproduce._E_STATES for v in state[3:]}
    for rows in tables.values():
        for row in rows:
            for text in [*row, *(v for v in row.values() if isinstance(v, str))]:
                allowed |= set(_numbers(text))
    return allowed


@pytest.mark.parametrize("study", sorted(STUDIES))
def test_committed_page_holds_the_notes_of_the_committed_tables(study):
    assert f"\n{study_notes(RESULTS, study)}\n" in PAGE.read_text()


def _typed(note, tables: dict, monkeypatch) -> list[float]:
    """Scale every table number at random: a number in ``note(tables)`` that stays put in every
    try is not computed from the tables; those of them the notes may not quote (``_allowed``).
    The notes' rounding is widened to 12 digits meanwhile, so that no computed number can
    round to the same text by chance."""
    monkeypatch.setattr(reproduce, "_g", lambda x, digits=2: f"{x:.12g}")
    tries = [set(_numbers(note(_perturbed(tables, seed)))) for seed in range(3)]
    fixed = [x for x in _numbers(note(tables)) if all(x in numbers for numbers in tries)]
    allowed = _allowed(tables)
    return [x for x in fixed if not any(math.isclose(x, a, rel_tol=1e-9) for a in allowed)]


@pytest.mark.parametrize("study", sorted(STUDIES))
def test_every_number_in_the_notes_follows_the_tables(study, monkeypatch):
    tables = read_tables(RESULTS, study)
    assert _numbers(reproduce.NOTES[study](tables)), "the notes quote no number"
    typed = _typed(reproduce.NOTES[study], tables, monkeypatch)
    assert not typed, f"Ref {study} notes quote numbers no table gives: {typed}"


def test_a_typed_number_is_caught(monkeypatch):
    """The check fails on a note with a number typed into its text."""

    def note(tables):
        return reproduce.NOTES["E"](tables) + " The seat moves 17.3 % less."

    assert _typed(note, read_tables(RESULTS, "E"), monkeypatch) == [17.3]
