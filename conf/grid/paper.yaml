# The paper's grid spacing Delta = 0.21 xi
dx: 0.21
