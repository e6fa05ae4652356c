"""The compiled parts of flexmm (Cython), top-level extension modules: the streaming Newmark
march's inner loop (kernels/_flexmm_newmark.pyx) and the term splines' slopes
(kernels/_flexmm_spline.pyx). Everything else is declared in pyproject.toml."""

from Cython.Build import cythonize
from setuptools import Extension, setup

setup(
    ext_modules=cythonize(
        [
            Extension(
                "_flexmm_newmark",
                ["kernels/_flexmm_newmark.pyx"],
                # the loops are axpys over contiguous rows: -O3 vectorises them without
                # reordering any sum (no -ffast-math: the same bits on every run)
                extra_compile_args=["-O3"],
            ),
            Extension("_flexmm_spline", ["kernels/_flexmm_spline.pyx"], extra_compile_args=["-O3"]),
        ],
        language_level=3,
    )
)
