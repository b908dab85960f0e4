"""Evaluation: benchmarks (and, later, suites, runner, tables and figures)."""
