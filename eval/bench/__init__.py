"""Benchmarks: kernels, the navigator, StageNav and evaluation throughput (docs/architecture.md)."""
