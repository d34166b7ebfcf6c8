"""Environments of plastic-torch. ``envs.hfo`` is the batched Half Field Offense simulator."""
