# The paper's grid spacing Delta = 0.21 xi
dx: 0.21
# conv (conv2d / conv_transpose2d) or shift (the same kernels as shifted slices)
stencil: conv
