"""The NavConfig field classes are kept once (envs/config.py) and used by the policy check and the evaluation."""

import dataclasses

from macronav.envs.config import EPISODE_FIELDS, OBSERVATION_FIELDS, NavConfig


def test_field_classes_are_disjoint_navconfig_fields():
    names = {f.name for f in dataclasses.fields(NavConfig)}
    assert set(OBSERVATION_FIELDS) <= names and set(EPISODE_FIELDS) <= names
    assert not set(OBSERVATION_FIELDS) & set(EPISODE_FIELDS)
    assert len(set(OBSERVATION_FIELDS)) == len(OBSERVATION_FIELDS) and len(set(EPISODE_FIELDS)) == len(EPISODE_FIELDS)


def test_agent_and_runner_use_them():
    from macronav.evaluation import runner
    from macronav.rl import agent

    assert agent.OBSERVATION_FIELDS is OBSERVATION_FIELDS
    assert runner.EPISODE_FIELDS is EPISODE_FIELDS
    trained = NavConfig(sensor_range_m=7.0, map_width=99)
    here = NavConfig(sensor_range_m=12.0, map_width=321)

    class Trained:
        nav_config = trained

    resolved = runner._resolve_config(Trained(), here)
    assert resolved.sensor_range_m == 7.0 and resolved.map_width == 321
