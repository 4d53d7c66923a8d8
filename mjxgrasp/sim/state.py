"""What MuJoCo computes a step from, as MJX Data fields (one list for every backend)."""

# The state: given these (and the inputs ctrl and xfrc_applied) MuJoCo recomputes everything
# else of Data at the next step. A world frozen in these stays at its last finite state.
STATE_FIELDS = ("qpos", "qvel", "act", "qacc_warmstart", "time")
# with the controls held: where the force test starts each direction (a rollout's final state)
START_FIELDS = (*STATE_FIELDS, "ctrl")
