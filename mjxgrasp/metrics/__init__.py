"""Metrics on contact sets and trajectories: Algorithm 1 (checks), Q1 (quality), the six-axis
force test's directions (wrench), verdict margins, and the registry of checks (failures).
Imports only the base."""
