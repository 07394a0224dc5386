"""synthcap.host: the host description every benchmark prints, and its timing helper."""

from __future__ import annotations

import time

from synthcap.host import FEATURES, describe, load_line, mean_call_ms


def test_describe_names_the_cpu_the_cores_and_every_feature() -> None:
    text = describe()
    assert text.startswith("host: ") and " CPUs (" in text
    for feature in FEATURES:  # each printed, either present or after "no"
        assert feature in text


def test_load_line_is_the_load_average() -> None:
    assert load_line().startswith("load average")


def test_mean_call_ms_warms_up_once_and_averages_the_repeats() -> None:
    calls = []

    def sleep_10ms() -> None:
        calls.append(1)
        time.sleep(0.01)

    ms = mean_call_ms(sleep_10ms, 3)
    assert len(calls) == 4
    assert 9.5 <= ms <= 60.0
