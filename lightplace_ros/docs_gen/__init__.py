"""Generators of the docs\x27 generated files (`python -m lightplace_ros.docs_gen` regenerates all)."""
