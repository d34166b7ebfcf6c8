"""The one layer that joins learning (``plastic_torch``) to the simulator (``envs.hfo``).

* :mod:`~plastic_torch.app.config` -- the typed experiment config (every CLI flag is a field);
* :mod:`~plastic_torch.app.seeds` -- every random stream's seed, derived from the one ``seed``;
* :mod:`~plastic_torch.app.run_dir` -- a run folder, its ``config.toml`` and ``provenance.json``;
* :mod:`~plastic_torch.app.task` -- the environment's facts as a :class:`~plastic_torch.contract.
  TaskSpec`, env factories, the library's metadata;
* :mod:`~plastic_torch.app.stages` -- collect, train, evaluate, crossplay, heldout, capacity and
  reproduce, each ``run(config, run_dir) -> Path``;
* :mod:`~plastic_torch.app.reports` -- the evaluation's files and figures, the sanity table;
* :mod:`~plastic_torch.app.cli` -- the ``plastic`` command: flags -> config -> stage.

Only the console script and tests import this package; it is the only part of ``plastic_torch``
that imports ``envs``.
"""
