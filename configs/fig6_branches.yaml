# Paper Fig. 6 by continuation: the branches of cycles off the Hopf point for uniform and
# graded (n = 5) magnetization, P = 0 and 40, U 6 to 16 (N = 4 as in the paper), with their
# Floquet multipliers and the bifurcations on them (hmspipe plot draws them).
name: fig6_branches
method: continuation
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.0018}
numerics: paper   # N = 4, each bifurcation checked at N = 6 and 8
sweep:
  U: [6, 16]
  P: [0, 40]
  n: [uniform, 5]
