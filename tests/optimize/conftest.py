import pytest


@pytest.fixture
def planar_config():
    """A short planar walking rollout: the fastest configuration that exercises the sim."""
    from worker.optimize.simconfig import replace_config
    from worker.sim import PRESETS

    return replace_config(PRESETS["planar-walk-1.25"].config, duration=0.6)
