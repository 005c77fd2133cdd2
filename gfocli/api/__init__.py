"""The optimiser as a library for control loops: :class:`~.optimizer.GraspOptimizer` (one solve per control
step, warm-started from the last), its :class:`~.solution.Solution`, and
:func:`~.scenario_problem.problem_from_scenario` (a step's problem from a scenario and the robot's state);
:func:`~.trajectory.solve_trajectory` (a whole trajectory of one grasp from stacked arrays).

Nothing is imported here: ``import gfocli`` stays light and ``gfocli.GraspOptimizer`` loads these modules
on first use (docs/python-api.md, "Use the optimiser in a control loop").
"""
