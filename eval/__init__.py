"""Evaluation: the harness (suites, the runner, reports, figures, intervals); benchmarks in ``eval.bench``, studies and one-off tools in ``eval.studies`` (docs/architecture.md)."""
