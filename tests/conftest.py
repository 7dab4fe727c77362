"""Hypothesis profiles: ``default`` for the suite; ``fuzz`` for long runs (the counts in
benchmarks/RESULTS.md): ``pytest --hypothesis-profile=fuzz tests/engine tests/io``."""

from hypothesis import settings

settings.register_profile("fuzz", max_examples=2000)
