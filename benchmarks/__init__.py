"""Regression benchmarks for airspeed velocity (asv.conf.json at the top of the repository).

asv installs each commit it measures into an environment of its own and runs these benchmarks
against it; the benchmarks themselves come from this checkout, so every commit is measured on
the same scenes. docs/performance.md, "Regression benchmarks", says what each one measures.
"""
