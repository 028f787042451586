"""Load the scenario cases (config/cases.yaml) into turn profiles and initial velocities."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import yaml

from auv_sim.kinematics import TurnProfile


@dataclass(frozen=True)
class Case:
    name: str
    description: str
    heading: float
    speed: float
    vertical_speed: float
    profile: TurnProfile

    def initial_velocity(self) -> np.ndarray:
        return np.array([self.speed * np.cos(self.heading), self.speed * np.sin(self.heading),
                         self.vertical_speed])


def default_cases_file() -> str:
    from ament_index_python.packages import get_package_share_directory

    return os.path.join(get_package_share_directory("auv_sim"), "config", "cases.yaml")


def load_cases(path: str | None = None) -> dict:
    with open(path or default_cases_file(), encoding="utf-8") as fh:
        raw = yaml.safe_load(fh)
    cases = {}
    for name, spec in raw.items():
        try:
            cases[name] = Case(name, str(spec.get("description", "")), float(spec["heading"]),
                               float(spec["speed"]), float(spec.get("vertical_speed", 0.0)),
                               TurnProfile(tuple((float(d), float(r)) for d, r in spec.get("segments", []))))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"case '{name}' in {path}: {exc}") from exc
        if not cases[name].speed >= 0:
            raise ValueError(f"case '{name}': speed must be >= 0")
    return cases
