"""The sweep's job engine on a local Ray instance (started here, as ``synthcap sweep`` starts
it): its jobs run at the driver's niceness, not at Ray's default nice 15 (which on a busy
machine would give the sweep's work a small share of the CPUs beside the same commands by hand)."""

from __future__ import annotations

import os

import pytest

from synthcap.job_engine import Engine


def test_a_local_ray_engine_runs_its_jobs_at_the_drivers_niceness():
    ray = pytest.importorskip("ray")
    assert not ray.is_initialized(), "another test left Ray running: the engine would not start its own instance"
    with Engine(num_cpus=1) as engine:
        engine.submit("niceness", os.nice, 0)  # os.nice(0): the process's niceness, unchanged
        ((job, niceness),) = list(engine.as_completed())
    assert job.name == "niceness" and niceness == os.nice(0)
    assert not ray.is_initialized()  # the engine stopped the instance it started


class _FailingRay:
    """Ray's module as a busy machine shows it: ``init`` raises Ray's bare start-up timeout the
    first ``failures`` times (the real message, ray/_private/node.py)."""

    def __init__(self, failures: int):
        self.failures, self.inits, self.shutdowns = failures, 0, 0

    def init(self, **kwargs):
        self.inits += 1
        if self.inits <= self.failures:
            raise Exception("The current node timed out during startup. This could happen because some of the "
                            "raylet failed to startup or the GCS has become overloaded.")

    def shutdown(self):
        self.shutdowns += 1


def test_a_local_ray_start_that_times_out_is_tried_again_then_named():
    from synthcap.errors import SynthcapError
    from synthcap.job_engine import _start_local_ray

    once = _FailingRay(failures=1)
    _start_local_ray(once, 2)
    assert (once.inits, once.shutdowns) == (2, 1)  # the half-started instance was stopped, the second start kept

    never = _FailingRay(failures=5)
    with pytest.raises(SynthcapError, match=r"did not start in 2 tries .*timed out during startup.*--processes"):
        _start_local_ray(never, 2)
    assert never.inits == 2


@pytest.mark.parametrize("flags, engine", [([], (None, True)), (["--processes"], (None, True)), (["--ray"], (None, False)),
                                           (["--ray", "auto"], ("auto", False)),
                                           (["--ray", "10.0.0.1:6379"], ("10.0.0.1:6379", False))])
def test_synthcap_sweep_runs_plain_processes_unless_ray_is_asked_for(flags, engine, tmp_path):
    """No flag: plain processes (a local Ray instance costs its start and ran the takes slower on
    a small machine); --ray alone: a local Ray instance; --ray auto / ADDRESS: a cluster."""
    from synthcap.cli import build_parser
    from synthcap.sweep.cli import engine_from_args

    made = engine_from_args(build_parser().parse_args(["sweep", "spec.toml", "--out", str(tmp_path), *flags]))
    assert (made.address, made.processes) == engine


def test_synthcap_sweep_refuses_ray_and_processes_together(tmp_path):
    from synthcap.cli import build_parser
    from synthcap.errors import ConfigError
    from synthcap.sweep.cli import engine_from_args

    args = build_parser().parse_args(["sweep", "spec.toml", "--out", str(tmp_path), "--ray", "--processes"])
    with pytest.raises(ConfigError, match="leave out --ray"):
        engine_from_args(args)
