"""Batches: evaluate_grasp over worlds (evaluate, result), device sharding, multi-host runs.
Imports sim and everything below."""
