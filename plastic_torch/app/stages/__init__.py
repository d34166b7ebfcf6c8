"""The experiment stages, each ``run(config, run_dir) -> Path`` (no argparse): collect, train,
evaluate, crossplay, playstyles, heldout, capacity and reproduce (all of them in order)."""

from plastic_torch.app.stages import (
    capacity,
    collect,
    crossplay,
    evaluate,
    heldout,
    playstyles,
    reproduce,
    train,
)

STAGES = {
    "collect": collect.run,
    "train": train.run,
    "evaluate": evaluate.run,
    "crossplay": crossplay.run,
    "playstyles": playstyles.run,
    "heldout": heldout.run,
    "capacity": capacity.run,
    "reproduce": reproduce.run,
}

__all__ = ["STAGES"]
