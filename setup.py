"""The compiled part of rockbounce: the surrogate's fused kernel evaluation (metadata: pyproject.toml)."""

from setuptools import Extension, setup

setup(ext_modules=[Extension(
    "rockbounce.surrogate._kernels", ["rockbounce/surrogate/_kernels.c"],
    # Vectorised sqrt/exp (libmvec) without -ffast-math, which would also flush subnormals
    # to zero for the whole process; -march=native: built where it runs (a source install);
    # -ffp-contract=off: no fused multiply-adds, so the one-query path rounds as numpy does.
    extra_compile_args=["-O3", "-march=native", "-fno-math-errno", "-fno-trapping-math", "-ffp-contract=off",
                        "-fopenmp-simd"],
    libraries=["m"],
)])
