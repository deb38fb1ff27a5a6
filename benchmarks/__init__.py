"""flexsat benchmarks: run ``python -m benchmarks`` (``--quick`` for a short run)."""
