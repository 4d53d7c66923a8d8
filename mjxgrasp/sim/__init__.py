"""The simulation: one closed-loop grasp rollout per world (rollout), its hand-object contacts,
the MuJoCo Warp backend. Imports model, grasp, metrics and the base."""
