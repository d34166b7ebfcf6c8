"""Tools over the simulator: benchmarks, the soak, the sanity rates, the behaviour report.

Imported only by the `plastic` command (``plastic_torch.app``) and by tests.
"""
