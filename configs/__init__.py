"""Hyper-parameters: configs/shared.py holds the defaults and per-task overrides all agents share,
configs/<agent>.py each agent's own; configs/test/ the CPU-scale presets. `agent_config(...)` resolves them, in
the order defaults (shared < agent) < task (shared < agent) < preset < user overrides."""

from __future__ import annotations

import importlib

from configs import shared
from envs.registry import parse
from mjx_o2o.agents import get_agent
from mjx_o2o.agents.common import config_from_dict


def agent_values(agent: str, env_name: str, preset: str | None = None, overrides: dict | None = None) -> dict:
    get_agent(agent)  # validates the name
    module = importlib.import_module(f"configs.{agent}")
    family = parse(env_name)[0].family
    values = {**shared.DEFAULTS, **module.DEFAULTS,
              **shared.TASK_OVERRIDES.get(family, {}), **module.TASK_OVERRIDES.get(family, {})}
    if preset is not None:
        values.update(preset_module(preset).AGENT_OVERRIDES.get("*", {}))
        values.update(preset_module(preset).AGENT_OVERRIDES.get(agent, {}))
    values.update({k: v for k, v in (overrides or {}).items() if v is not None})
    return values


def agent_config(agent: str, env_name: str, preset: str | None = None, overrides: dict | None = None):
    return config_from_dict(get_agent(agent).Config, agent_values(agent, env_name, preset, overrides))


def run_config(preset: str | None = None, **given):
    """A RunConfig from the values a user gave; a preset fills in only the ones not given."""
    from mjx_o2o.train.config import RunConfig

    values = dict(preset_module(preset).RUN_OVERRIDES) if preset is not None else {}
    values.update({k: v for k, v in given.items() if v is not None})
    return RunConfig(preset=preset, **values)


def preset_module(preset: str):
    try:
        return importlib.import_module(f"configs.{preset}")
    except ModuleNotFoundError as err:
        raise ValueError(f"Unknown preset {preset!r}; the presets are: test.") from err
