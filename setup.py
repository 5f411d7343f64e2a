"""Build the optional compiled parts (falcon_core's kernel, the map filter's update); without a C compiler the
package installs on NumPy alone."""

import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup


def compiled(name: str, source: str) -> Extension:
    """An optional extension compiled against NumPy, rounding as NumPy does."""
    return Extension(
        name,
        [source],
        include_dirs=[numpy.get_include()],
        define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
        # no fused multiply-add: a compiled path must round exactly as its NumPy reference does
        extra_compile_args=["-O2", "-ffp-contract=off"],
        optional=True,
    )


kernels = [
    compiled("falcon_core._node_arrays", "falcon_core/_node_arrays.pyx"),  # the owner of a network's arrays
    compiled("falcon_core._falcon_kernel", "falcon_core/_falcon_kernel.pyx"),  # TD-FALCON's per-step path
    compiled("falcon_core._bp_kernel", "falcon_core/_bp_kernel.pyx"),  # the BP baseline's per-step path
    compiled("physics_minefield._map_update", "physics_minefield/_map_update.pyx"),  # the map filter's update
]
extensions = cythonize(kernels, compiler_directives={"language_level": 3}, quiet=True)
for extension in extensions:
    extension.optional = True  # cythonize() returns new Extension objects without the flag: a failed compile warns

setup(ext_modules=extensions)
