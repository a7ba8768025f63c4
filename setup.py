"""The compiled part of rockbounce: the surrogate's fused kernel evaluation (metadata: pyproject.toml)."""

from setuptools import Extension, setup

setup(ext_modules=[Extension(
    "rockbounce.surrogate._kernels", ["rockbounce/surrogate/_kernels.c"],
    # Vectorised sqrt/exp (libmvec) without -ffast-math, which would also flush subnormals
    # to zero for the whole process; -march=native: built where it runs (a source install);
    # -ffp-contract=off: no fused multiply-adds, so the one-query path rounds as numpy does;
    # -mprefer-vector-width=256: gcc tunes AMD Zen 1 (and what reports itself so) for 128-bit
    # vectors, i.e. libmvec's 2-lane exp; the 4-lane one is faster here (model_query_speed.json).
    extra_compile_args=["-O3", "-march=native", "-fno-math-errno", "-fno-trapping-math", "-ffp-contract=off",
                        "-fopenmp-simd", "-mprefer-vector-width=256"],
    libraries=["m"],
)])
