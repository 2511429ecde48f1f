"""Flying a model on the map being edited: live, frame by frame, and recorded as a GIF.

Both go through ``uavsim.app.recording.video`` (``flight`` builds the env from the map as it would be
saved and checks the policy against it; ``record`` writes the GIF), so a flight recorded with the
same seed is the flight shown live: reset with ``seed``, the policy deterministic.

A model is flown with the sensor and reward it trained with (``uavsim.app.envs.trained_settings``:
the lidar that sees the arena walls of the recommended ``mptd3-kT30-walls-simple``, its k_T = 30),
as every command that flies a model does, unless ``--env-kwargs`` sets them: its observations
would mean something else under another lidar.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from uavsim.app.envs import kwargs as envkw
from uavsim.app.zoo.catalog import RECOMMENDED

DEFAULT_MODEL = RECOMMENDED
"""What ``f`` flies unless ``--model`` says otherwise (``uavsim models`` lists the shipped ones)."""
SCRIPTED = ("random", "pursuit")


def flight_settings(model: str, env_kwargs: dict[str, Any], doc: Any = None) -> tuple[dict[str, Any], str]:
    """The env settings to fly ``model`` with on the map ``doc`` (None: a map with the default
    lidar and reward), and the line saying what was applied from its training (or "")."""
    from uavsim.app import envs
    from uavsim.app.zoo.catalog import load_policy

    settings = envkw.merge(env_kwargs)
    if model in SCRIPTED:
        return settings, ""
    tested = None
    if doc is not None:
        from uavsim.scenario import load_scenario

        try:
            tested = load_scenario(doc)
        except (ValueError, OSError):
            tested = None  # flying it reports what is wrong with the map
    run = getattr(load_policy(model), "run", None) or {}
    applied = envs.trained_settings(run, tested, given=settings)
    if not applied:
        return settings, ""
    return {**applied, **settings}, envs.applied_line(model, applied, tuple(envs.flown_with(run)))


class LiveFlight:
    """One episode of ``model`` on ``doc``, stepped by the caller (``step`` -> the new frame)."""

    def __init__(self, model: str, doc: dict, settings: dict[str, Any], seed: int, size: int) -> None:
        from uavsim.app.recording.video import flight

        self.seed = seed
        self.env, self._act, self.name, _choice = flight(model, doc, settings, render_mode="rgb_array",
                                                         size=size, seed=seed)
        try:
            self._obs, _info = self.env.reset(seed=seed)
            self.frame = self.env.render()
        except BaseException:
            self.env.close()
            raise
        self.steps = 0
        self.outcome: str | None = None
        self.done = False

    def step(self):
        """One env step (nothing once the episode ended); the frame to show."""
        if not self.done:
            self._obs, _r, terminated, truncated, info = self.env.step(self._act(self._obs))
            self.steps += 1
            self.frame = self.env.render()
            if terminated or truncated:
                self.done, self.outcome = True, info.get("outcome")
        return self.frame

    def close(self) -> None:
        self.env.close()


class Pilot:
    """The model the editor flies, its settings (worked out at the first flight) and the seeds:
    flight k (from 0) is reset with ``seed + k``; ``g`` records the last one flown."""

    def __init__(self, model: str = DEFAULT_MODEL, env_kwargs: dict[str, Any] | None = None, seed: int = 0,
                 size: int = 600, gif_dir: Path = Path("results")) -> None:
        self.model = model
        self.env_kwargs = dict(env_kwargs or {})
        self.next_seed = seed
        self.size = size
        self.gif_dir = Path(gif_dir)
        self._settings: tuple[dict[str, Any], str] | None = None
        self.flown: list[tuple[int, str | None, int]] = []
        """(seed, outcome, steps) of each flight that ended."""
        self.gifs: list[tuple[Path, int, str | None, int]] = []
        """(GIF, seed, outcome, steps) of each recording."""

    def settings(self, doc: Any = None) -> tuple[dict[str, Any], str]:
        """The settings of every flight, worked out against the map at the first one (the editor
        changes obstacles and the arena, never the lidar or the reward); printed once on stderr."""
        if self._settings is None:
            self._settings = flight_settings(self.model, self.env_kwargs, doc)
            if self._settings[1]:
                import sys

                print(f"uavsim edit: {self._settings[1]}", file=sys.stderr)
        return self._settings

    def fly(self, doc: dict, size: int | None = None) -> LiveFlight:
        """Start the next flight, drawn ``size`` pixels wide (default ``self.size``)."""
        settings, _note = self.settings(doc)
        live = LiveFlight(self.model, doc, settings, self.next_seed, size or self.size)
        self.next_seed += 1
        return live

    def last_seed(self) -> int:
        """The seed of the last flight started (of the next one when none was)."""
        return self.flown[-1][0] if self.flown else self.next_seed

    def gif_path(self, map_name: str, seed: int) -> Path:
        model = Path(self.model).stem if ("/" in self.model or self.model.endswith(".pt")) else self.model
        return self.gif_dir / f"{map_name}-{model}-seed{seed}.gif"

    def record(self, doc: dict, map_name: str, seed: int):
        """Record the flight of ``seed`` on ``doc`` as a GIF (and its final frame as a PNG)."""
        from uavsim.app.recording.video import record

        settings, _note = self.settings(doc)
        out = self.gif_path(map_name, seed)
        rec = record(self.model, scenario=doc, out=out, seed=seed, size=self.size, env_kwargs=settings)
        _ep, outcome, steps, _return = rec.episodes[0]
        self.gifs.append((out, seed, outcome, steps))
        return out, rec
