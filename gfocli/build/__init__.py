"""Per-step problems from a scenario: the robot model (pinocchio), the joint trajectory, the object
wrench h_e and the builder that turns them into one :class:`~gfocli.model.problem.GraspProblem` a step."""
