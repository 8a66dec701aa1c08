"""The package's compiled part, mocap.bvh's kernels in C (everything else is in pyproject.toml).

Optional: where they cannot be built (no C compiler or Python headers) the install goes on and the
reader computes the same with numpy.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "mocap._native",
            sources=["mocap/_native.c"],
            # Each product and sum rounded on its own, as numpy rounds them (no fused multiply-add).
            extra_compile_args=["-ffp-contract=off"],
            optional=True,
        )
    ]
)
