"""Build the optional compiled kernel of falcon_core; without a C compiler the package installs on NumPy alone."""

import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup

kernel = Extension(
    "falcon_core._kernel",
    ["falcon_core/_kernel.pyx"],
    include_dirs=[numpy.get_include()],
    define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
    # no fused multiply-add: the kernel must round exactly as the NumPy backend does
    extra_compile_args=["-O2", "-ffp-contract=off"],
    optional=True,
)

extensions = cythonize([kernel], compiler_directives={"language_level": 3}, quiet=True)
for extension in extensions:
    extension.optional = True  # cythonize() returns new Extension objects without the flag: a failed compile warns

setup(ext_modules=extensions)
