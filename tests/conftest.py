"""Tests that run daemons, simulators or cameras against the wall clock are marked
`realtime` where they are written (`pytestmark = pytest.mark.realtime`): `.ci/run` runs them
on their own after the rest, which runs two at a time, so that CPU contention never
stretches a real-time deadline into a failure."""
