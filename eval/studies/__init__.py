"""Studies and one-off tools: tuning, the ulp probe, robustness factors, the learning curve, Tables 2 and 5, shipping a checkpoint, the documented-numbers check (docs/architecture.md)."""
