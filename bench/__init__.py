"""Benchmarks (`make bench`): measured, never asserted by the test suite."""
