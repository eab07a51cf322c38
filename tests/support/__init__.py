"""Helpers the tests share: analytic references, scenes of several objects, hostile files, and
skips for renderers a test needs."""
