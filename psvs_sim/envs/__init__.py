"""Gymnasium environments: Servo-v1, Track-v1, Replay-v1."""
