"""Feedback linearization, tracking gains and reference trajectories."""
