# The paper's grid spacing Delta = 0.21 xi
dx: 0.21
# shift (the kernels as shifted slices) or conv (conv2d / conv_transpose2d): docs/numerics.md, "One discrete energy"
stencil: shift
