"""plastic-torch: PLASTIC-Policy (Barrett & Stone, AAAI 2015) and its baselines in PyTorch.

This package is environment-agnostic (tile coding, Fitted Q Iteration, teammate models, policy
selection, evaluation); the HFO simulator lives in the sibling package ``envs``. Only the CLI
(:mod:`plastic_torch.cli`) imports both.
"""

__version__ = "0.1.0"
