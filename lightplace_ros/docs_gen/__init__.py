"""Generators of the docs' generated files (`python -m lightplace_ros.docs_gen` regenerates all)."""
