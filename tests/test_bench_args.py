"""The benches refuse a count below 1 (rounds, repeats, samples) by name, before any timing:
argparse's one-line error, never a median of nothing or a zero-length array's traceback."""

from __future__ import annotations

import importlib

import pytest

CASES = [
    ("sweep_bench", "--rounds"), ("sweep_bench", "--lam"), ("figures_bench", "--rounds"),
    ("identify_bench", "--samples"), ("identify_bench", "--repeat"), ("identify_bench", "--big"),
    ("gen_bench", "--reps"), ("gen_bench", "--rounds"), ("gen_bench", "--batch"),
    ("gen_bench", "--c-calls"), ("growth_bench", "--max-n"), ("derive_bench", "--repeat"),
]  # fmt: skip


@pytest.mark.parametrize("bench, option", CASES)
@pytest.mark.parametrize("value", ["0", "-2", "three"])
def test_a_count_below_one_is_refused_by_name(bench, option, value, capsys):
    main = importlib.import_module(f"bench.{bench}").main
    with pytest.raises(SystemExit) as exc:
        main([option, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}: expected an integer >= 1, got '{value}'" in err


def test_count_takes_integers_from_one():
    from bench.results import count

    assert count("1") == 1 and count("200000") == 200_000
