# Past the paper's range: the uniform pipe at P = 40, N = 4, U = 12 to 16, swept up and
# down with warm starts. Cycles with up to 32 maxima per period settle; what does not settle
# is classified (quasi-periodic, chaotic, slow transient) and stopped once recognised.
name: motion
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.0018}
field: {P: 40.0}
numerics: {preset: paper, truncation: false}   # N = 4: see configs/motion_converged.yaml
sweep:
  U: 12:16:33
continuation: {direction: both}
outputs: [envelope, poincare]
