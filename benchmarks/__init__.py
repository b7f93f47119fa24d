"""sparedof's benchmark harness and benchmarks (medians, ratios, never timed tests)."""
