"""Evaluating visual-servo controllers: controller specs and the per-episode metrics."""
