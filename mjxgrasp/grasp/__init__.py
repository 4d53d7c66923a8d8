"""The grasp: where the fingertips go (planner) and the joint angles that put them there (ik,
on each finger's own chain: finger_kinematics). Imports the model, the hands and the base."""
