"""Evaluation: metrics, drift analysis, the benchmark runner (specs, store, backends, reports), export."""
