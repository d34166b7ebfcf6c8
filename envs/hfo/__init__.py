"""Half Field Offense, simulated in torch over many episodes at once.

Layers, each usable on its own:

* :mod:`envs.hfo.params` -- ``ServerParams`` (rcssserver 15.2.2 defaults) and ``HFOConfig`` (task);
* :mod:`envs.hfo.state` -- ``WorldState`` (``[B, ...]`` tensors) and ``Commands``;
* :mod:`envs.hfo.physics` -- pure cycle function (dash, turn, kick, noise, collisions, stamina);
* :mod:`envs.hfo.referee` -- start positions and end statuses;
* :mod:`envs.hfo.simulator` -- ``HFOSimulator``, which holds the state and the generator;
* :mod:`envs.hfo.render` -- PNG pictures and animated replays.
"""

from envs.hfo.params import ConfigError, HFOConfig, ServerParams
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Command, Commands, Side, Status, WorldState

__all__ = [
    "Command",
    "Commands",
    "ConfigError",
    "HFOConfig",
    "HFOSimulator",
    "ServerParams",
    "Side",
    "Status",
    "WorldState",
]

#: Bumped when the simulated behaviour changes (not for refactors or speed-ups).
SIMULATOR_VERSION = "0.1"
