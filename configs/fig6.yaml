# Paper Fig. 6: steady-state max/min of tip rotation, eta, zeta and stress against U for
# uniform and graded (n = 5) magnetization, P = 0 and 40 (N = 4 as in the paper).
name: fig6
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.0018}
numerics: paper   # N = 4 on Eq. (19); configs/fig6_converged.yaml is the pipe's answer
sweep:
  U: 6:16:41
  P: [0, 40]
  n: [uniform, 5]
outputs: [envelope, linear_ucr]
