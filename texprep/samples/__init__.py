"""Procedural sample data for demos, tests and benchmarks (deterministic, no downloads)."""

from texprep.samples.packs import gl_normal, sample_height, write_sample_pack

__all__ = ["gl_normal", "sample_height", "write_sample_pack"]
