"""Test-wide settings.

Hypothesis runs derandomized by default (the same examples on every machine and every run),
so the README's test command and CI give one answer. To search new examples at random, run
``python -m pytest tests --hypothesis-profile=explore`` (or pass ``--hypothesis-seed=N``).
"""

from hypothesis import settings

settings.register_profile("repro", derandomize=True)
settings.register_profile("explore", derandomize=False, max_examples=300)
settings.load_profile("repro")
