"""Type stubs of the native module ``omnipbc._native`` (the Rust extension); use the
package ``omnipbc``, which wraps it."""

from typing import Dict, List, Optional, Tuple

import numpy as np

COLUMNS: List[str]
VERSION: str

class ScenarioError(ValueError):
    """An invalid scenario: the CLI's message (file, key, found, expected)."""

class RunError(RuntimeError):
    """A run that stopped early; ``result`` holds the partial result."""

class InternalError(RuntimeError):
    """A bug in omnipbc (a Rust panic caught at the Python boundary)."""

class Scenario:
    """A validated scenario and its TOML text."""

    @staticmethod
    def load(path: str) -> Scenario: ...
    @staticmethod
    def from_toml(text: str, name: str) -> Scenario: ...
    @staticmethod
    def from_json(json: str, name: str) -> Scenario: ...
    def with_values(self, values: List[Tuple[str, float]]) -> Scenario: ...
    def to_toml(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def file(self) -> str: ...
    @property
    def warnings(self) -> List[str]: ...
    @property
    def duration(self) -> float: ...

class Run:
    """A finished or partial run, kept for ``save``."""

    def save(self, dir: str, overwrite: bool) -> None: ...
    def timeseries_csv(self) -> str: ...

RunTuple = Tuple[Run, Dict[str, np.ndarray], str, Optional[Tuple[float, str]]]

def run(scenario: Scenario) -> RunTuple: ...
def model(scenario: Scenario) -> str: ...
def compare(scenario: Scenario, controllers: List[str]) -> Tuple[List[RunTuple], str]: ...
def default_controllers() -> List[str]: ...
def sweep_spec(
    scenario: Scenario,
    grid: List[Tuple[str, float, float, int]],
    sampled: List[Tuple[str, float, float]],
    runs: Optional[int],
    seed: int,
    seed_key: Optional[str],
) -> Tuple[str, List[str], int]: ...
def sweep_rows(spec_json: str, start: int, stop: int, threads: Optional[int] = None) -> List[str]: ...
def _panic_for_test(in_worker_thread: bool) -> None: ...
