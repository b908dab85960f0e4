"""Evaluation: suites, the runner, reports, figures, Tables 2 and 5, and the benchmarks."""
