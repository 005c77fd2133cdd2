"""``gfo bench``: re-measure the paper's timings, and gfocli's own, on this machine. One benchmark per module:

- :mod:`.table1`: the paper's Table I (time per step of each case on the two case studies);
- :mod:`.flops`: Section VII-B, the flops of forming the projectors Q (eq. 23) and Qbar (eq. 28);
- :mod:`.run`: the whole ``gfo run`` of each case study against the bare kinematics it needs, and the
  start-up floor (:mod:`.startup_floor`, a program of its own);
- :mod:`.solvers`: newton, gradient-flow and clarabel on the same steps, cold and warm, on the case
  studies and on synthetic grasps of any size (:mod:`.problems`);
- :mod:`.contact_gap`: the per-step cost of the contacts' gap check against building the step;
- :mod:`.case_studies`: what they share: the case studies' scenario files and problems, the tables' cells.

No click here (the CLI, :mod:`gfocli.cli.bench`, parses options and prints). Nothing is imported here
either: ``python -m gfocli.bench.startup_floor`` times what it imports itself, and nothing else.
"""
