"""The environment: the epoch and its time scales, frames, and orbits."""
