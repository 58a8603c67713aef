"""Build script: every Cython source ext/NAME.pyx becomes the extension module lampreyib._NAME.

The kernels use typed memoryviews only (no NumPy C API), so no NumPy headers are needed at
build time. C helper files named ext/NAME_c.c are compiled into the module of the same NAME.
"""
import glob
import os

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from Cython.Build import cythonize

HERE = os.path.dirname(os.path.abspath(__file__))


def extensions():
    exts = []
    # LAMPREYIB_ONLY=muscle,ib builds a subset (for kernel development); default: all.
    only = {s for s in os.environ.get("LAMPREYIB_ONLY", "").split(",") if s}
    for pyx in sorted(glob.glob(os.path.join("ext", "*.pyx"))):
        name = os.path.splitext(os.path.basename(pyx))[0]
        if only and name not in only:
            continue
        sources = [pyx]
        helper = os.path.join("ext", name + "_c.c")
        if os.path.exists(helper):
            sources.append(helper)
        exts.append(
            Extension(
                "lampreyib._" + name,
                sources,
                include_dirs=["ext"],
                extra_compile_args=["-O3", "-fno-math-errno", "-fno-trapping-math"],
            )
        )
    return cythonize(
        exts,
        language_level=3,
        compiler_directives={
            "boundscheck": False,
            "wraparound": False,
            "cdivision": True,
            "initializedcheck": False,
        },
    )


class BuildExt(build_ext):
    """``build_ext --inplace`` that puts each compiled module in place by a rename instead of
    overwriting the existing file: a simulation that is running keeps the module it loaded
    (a shared object overwritten in place changes the code under the running process)."""

    def copy_file(self, infile, outfile, *args, **kwargs):
        if not (self.inplace and os.path.exists(outfile)):
            return super().copy_file(infile, outfile, *args, **kwargs)
        tmp = f"{outfile}.tmp{os.getpid()}"
        _, copied = super().copy_file(infile, tmp, *args, **kwargs)
        os.replace(tmp, outfile)
        return outfile, copied


setup(ext_modules=extensions(), cmdclass={"build_ext": BuildExt})
