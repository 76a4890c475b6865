"""Simulated scenes for the baseline tests, rendered through capture once per test session."""
import sys
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # bench/ is not installed: it runs from the checkout

from bench.baselines.common import Scene  # noqa: E402


@lru_cache(maxsize=4)
def capture_only(name: str, seconds: float) -> tuple[Scene, list]:
    """The scene and its frames (SceneFrame list) through capture alone (no tracker)."""
    scene = Scene(name)
    return scene, list(scene.frames(seconds))
