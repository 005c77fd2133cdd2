"""The kernels' return codes: what a loop ended with, and why a step's fast path declined."""

# the optimisers (Newton, the flow): how the loop ended
CONVERGED = 0
MAX_ITER = 1
NO_DESCENT = 2
NUMERICAL = 3
FINISHED = 4  # the flow stopped short of the optimum and Newton finished the step from its point

# phase I: its verdict on the step
FEASIBLE = 0
INFEASIBLE = 1
UNDECIDED = 2

# a step from warm-start candidates (solve_packed, warm_step): the index of the candidate used (>= 0), or
NO_CANDIDATE = -1  # no candidate is strictly feasible (or there is no history)
STRUCTURE_CHANGED = -2  # the active set, the limits or J's pattern differ from the packed structure's
STALE_PINV = -3  # G moved away from the G whose pseudo-inverse was passed: refresh it and call again

#: what each ending of an optimiser means, for the step's message (Python side)
MESSAGES = {
    CONVERGED: "",
    MAX_ITER: "iteration cap reached",
    NO_DESCENT: "no further descent",
    NUMERICAL: "numerical failure (a Hessian block not positive definite, or a non-finite value)",
    FINISHED: "the flow stopped short of the optimum; Newton finished the step from its point",
}
