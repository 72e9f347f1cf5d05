"""The ``hsgnav-episodes/1`` format and the episode generator."""

from hsgnav.episodes.model import (
    EPISODES_FORMAT,
    TASKS,
    Episode,
    episodes_to_dict,
    load_episodes,
    parse_episodes,
    save_episodes,
)

__all__ = ["EPISODES_FORMAT", "TASKS", "Episode", "episodes_to_dict", "load_episodes",
           "parse_episodes", "save_episodes"]
