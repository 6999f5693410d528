"""``zest demo`` (default kind): one simulated outdoor episode with the simulated oracle."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from zestnav.navigation.episode import EpisodeResult, run_episode

__all__ = ["run_demo"]


def run_demo(out_dir: str | Path, *, scenario: str = "outdoor", method: str = "zest", seed: int = 0,
             episode: int = 0, config: Any = None, backend: str | None = None,
             animation: bool = False) -> tuple[EpisodeResult, list[Path]]:
    """Run one episode and write its figure (and optionally a GIF) into ``out_dir``.

    Returns the result and the written files (``episode.png`` first).
    """
    from zestnav.navigation.figures import episode_animation, episode_figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result, rec = run_episode(scenario, method, seed=seed, episode=episode, config=config, oracle_backend=backend,
                              record=True, frame_period_s=1.0 if animation else None)
    files = [episode_figure(result, rec, out / "episode.png")]
    if animation and rec.frames:
        files.append(episode_animation(result, rec, out / "episode.gif"))
    return result, files
