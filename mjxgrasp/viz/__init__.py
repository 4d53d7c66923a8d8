"""Pictures of rollouts: MuJoCo renders of recorded and replayed worlds, phase strips, GIFs.
Imports replay, batch and below."""
