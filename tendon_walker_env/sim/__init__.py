"""The simulated walker: the MuJoCo model (:mod:`.model`), its measurement system
(:mod:`.sensors`), the nominal gait and speed profile (:mod:`.gait`), the paper's nominal
controller (:mod:`.controller`, Python reference) and its compiled twin (:mod:`.native`),
one stepping loop (:mod:`.simulation`) and nominal rollouts (:mod:`.rollout`)."""
