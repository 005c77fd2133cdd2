# Which friction does the n = 6 bottle grasp need, and what do derated or stronger finger motors change?
# The whole trajectory resampled at 50 Hz (501 steps), solved by the exact Newton solver; the two torque
# limit rules of the scenario scaled together by 0.8, 1 and 1.2 (zip: they vary as one axis).
# Run: gfo sweep scenarios/sweeps/bottle-mu-limits.yaml; draw: gfo report scenarios/sweeps/bottle-mu-limits
scenario: ../bottle-pouring-n6.yaml
set: {dt: 0.02, solver.method: newton}
grid:
  contacts[*].mu: [0.8, 0.9, 1.0]
zip:
  torque_limits.joints[".*_thumb_j[1-3]"]: [0.4, 0.5, 0.6]
  torque_limits.joints[".*_(index|middle|ring|little)_j[1-3]"]: [0.1, 0.125, 0.15]
