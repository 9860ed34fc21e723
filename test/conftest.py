"""Helpers shared by the test files."""
from __future__ import annotations

from quad_psmc.io.config import gain_set


def tuned(mode: str, **overrides) -> dict:
    """The tuned gain set of ``mode`` (config/controllers/tuned.yaml) with ``overrides`` on top:
    the laws take whole gain dicts, so a test that changes one gain starts from this."""
    return {**gain_set('tuned', mode), **overrides}
