"""Replays in MuJoCo C of recorded MJX rollouts (crosscheck). Imports batch and below."""
