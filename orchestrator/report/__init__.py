"""Figures and the Section V report."""
