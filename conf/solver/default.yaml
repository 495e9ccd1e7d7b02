# How the step runs (torchfrac/kernels/fast.py and registry.py, docs/performance.md).
# compile: auto (the fast path wherever it is available: the fused C++ kernel on CPU, built once per
#   machine; torch.compile on CUDA, and on large CPU runs the fused kernel does not support),
#   true (the fast path; an error where there is none), false (eager step_fn)
compile: auto
# cpu_kernel: the CPU fast path: fused (one C++ pass per step, torchfrac/kernels/cpu_kernel.py) or inductor
#   (torch.compile of the nine-stage step)
cpu_kernel: fused
# cuda_kernel: the CUDA fast path: staged (nine torch.compile'd Triton stages) or fused (one Triton kernel
#   per step, torchfrac/kernels/triton_kernel.py; EXPERIMENTAL: checked in Triton's interpreter, never run on a GPU yet)
cuda_kernel: staged
# threads: torch CPU threads of the run; null: torch's default for a run alone, cores / n_jobs for each job
#   of a joblib sweep, cpus_per_task for a submitit job (torchfrac/jobs.py)
threads: null
