"""The grasp-force problem of one time step and its maths: contact models, the grasp map, the cost Phi
(eqs. 1-22), what a solve returns; and the small shared pieces (rotations, schedules, world geometry).

Nothing here knows about files, robots or solvers: every other stage builds on it.
"""
