"""The fluid step's FFTW transforms (lampreyib.fluid.FFTWTransforms: batched 1-D transforms, rows
then columns) against FFTW's own 2-D real transforms of the same arrays, on the paper's grid
and on the finer one (h halved). Each line: the median over interleaved rounds of one FFT set
(two forward, two inverse transforms), one thread. Run: python dev/fluid/fft_plans.py (one core,
~30 s; the plans are measured into a scratch wisdom file, not the machine's)."""
import os
import tempfile
import time

import numpy as np

os.environ.setdefault("LAMPREYIB_FFTW_WISDOM", os.path.join(tempfile.mkdtemp(), "wisdom"))

import pyfftw  # noqa: E402

from lampreyib.fluid import FFTWTransforms, Grid  # noqa: E402


def main(rounds=11):
    for ny, nx in ((216, 512), (432, 1024)):
        tr = FFTWTransforms(Grid(nx, ny, 1.0))
        a = pyfftw.empty_aligned((ny, nx))
        a[...] = np.random.default_rng(0).standard_normal((ny, nx))
        b = a.copy()
        A = pyfftw.empty_aligned((ny, nx // 2 + 1), dtype=complex)
        f2 = pyfftw.FFTW(a, A, axes=(0, 1), flags=("FFTW_MEASURE",), threads=1)
        i2 = pyfftw.FFTW(A, pyfftw.empty_aligned((ny, nx)), axes=(0, 1), direction="FFTW_BACKWARD",
                         flags=("FFTW_MEASURE", "FFTW_DESTROY_INPUT"), threads=1)
        a[...] = b   # FFTW_MEASURE overwrote it

        def batched():
            x, y = tr.forward(a, b)
            tr.inverse(x, y)

        def two_d():
            for r in (a, b):
                f2.update_arrays(r, A)
                f2.execute()
                i2.update_arrays(A, pyfftw.empty_aligned((ny, nx)))
                i2.execute()

        n = 20 if nx <= 512 else 5

        def t(f):
            t0 = time.perf_counter()
            for _ in range(n):
                f()
            return (time.perf_counter() - t0) / n * 1e3

        m = np.median([(t(batched), t(two_d)) for _ in range(rounds)], axis=0)
        print(f"{ny} x {nx}: batched 1-D {m[0]:.3f} ms, FFTW 2-D {m[1]:.3f} ms (ratio {m[1] / m[0]:.3f})")


if __name__ == "__main__":
    main()
