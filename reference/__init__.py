"""An independent reference model of flexsat's satellite: each boom a chain of rigid links.

Not part of flexsat and never imported by it. ``python -m reference`` regenerates the cached
results under ``tests/data/reference/``; see ``docs/verification.md``.
"""
