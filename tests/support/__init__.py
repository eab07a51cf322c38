"""Helpers the tests share: analytic references, the GPU-against-oracle check, scenes of several
objects, mesh and model files, hostile files, dataset checks, commands, a tweak page client, and
skips for renderers a test needs."""
