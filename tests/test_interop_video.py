"""Interop: Gymnasium's RecordVideo wrapper (moviepy, in the dev extra) records the env."""
from __future__ import annotations

import gymnasium as gym
import pytest

import uavsim

pytest.importorskip("moviepy")


def test_record_video_writes_an_mp4_of_each_episode(tmp_path):
    import imageio.v3 as iio

    env = gym.make(uavsim.ENV_ID, render_mode="rgb_array", render_size=120, max_steps=12)
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda i: True, name_prefix="pursuit")
    env.action_space.seed(0)
    steps = []
    for episode in range(2):
        env.reset(seed=episode)
        n, done = 0, False
        while not done:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            n += 1
            done = terminated or truncated
        steps.append(n)
    env.close()
    videos = sorted((tmp_path / "videos").glob("pursuit-episode-*.mp4"))
    assert [v.name for v in videos] == ["pursuit-episode-0.mp4", "pursuit-episode-1.mp4"]
    for video, n in zip(videos, steps):
        frames = iio.imread(video)
        assert len(frames) == n + 1  # the reset frame and one per step
        assert frames.shape[2] >= 120  # the arena (and the HUD panel beside it)

