# The scene of motion.yaml (the uniform pipe at P = 40, U = 12 to 16, swept up and down with
# warm starts) at the default target 1e-3 instead of the paper's N = 4: every case settles
# to a cycle with one maximum of the tip rotation per period, where N = 4 finds cycles of
# many maxima, a torus and chaos past U = 14.87 (artefacts of the truncation; an independent
# finite-element model of the pipe agrees with the converged cycles to about 0.3 %).
name: motion_converged
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.0018}
field: {P: 40.0}
sweep:
  U: 12:16:33
continuation: {direction: both}
outputs: [envelope, poincare]
