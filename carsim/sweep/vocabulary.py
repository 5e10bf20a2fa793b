"""The words for a sweep run's status and a plant's outcome: one vocabulary for the console,
``summary.md``, the pictures and the store.

The store keeps the keys (``ok``, ``check_failed``, ``failed``; ``converged``, …); everything
a person reads says them with these words, so "failed" only ever means that a run stopped.
"""

from __future__ import annotations

#: A run's ``status`` -> words: every check held / some check broke / the run stopped.
STATUS_WORDS: dict[str, str] = {
    "ok": "within every tolerance",
    "check_failed": "outside a tolerance",
    "failed": "run failed",
}
#: A plant's ``outcome_{plant}`` -> words, in the order the maps list them.
OUTCOME_WORDS: dict[str, str] = {
    "converged": "converged",
    "not_converged": "ran to the end, not converged",
    "singular": "controller singular",
    "sim_failure": "simulation failed",
    "error": "other error",
    "not_run": "not run",
}


def status_words(status: str) -> str:
    """Words of run status ``status`` (the key itself if unknown)."""
    return STATUS_WORDS.get(status, status)


def outcome_words(outcome: str) -> str:
    """Words of outcome ``outcome`` (the key itself if unknown)."""
    return OUTCOME_WORDS.get(outcome, outcome)
