"""Orchestration of the rig: road inputs, performance measures, reference simulator, CLI."""
