"""plastic-torch: PLASTIC-Policy (Barrett & Stone, AAAI 2015) and its baselines in PyTorch.

This package is environment-agnostic (tile coding, Fitted Q Iteration, teammate models, policy
selection, evaluation); the HFO simulator lives in the sibling package ``envs``. Only the joining
layer :mod:`plastic_torch.app` (the experiment config, the stages and the ``plastic`` command)
imports both; the rest learns what it must of a task from a :class:`~plastic_torch.contract.
TaskSpec`.
"""

__version__ = "0.1.0"
