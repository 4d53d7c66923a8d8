"""The grasp: where the fingertips go (planner) and the joint angles that put them there (ik).
Imports the model and the base."""
