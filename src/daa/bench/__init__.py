"""Benchmarks against reference implementations (`daa bench NAME`). Never timed tests."""
